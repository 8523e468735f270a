"""CP1's REST contracts: Arcus as the test adapter a CP1 test harness drives (``arcus serve-cp1``)."""
