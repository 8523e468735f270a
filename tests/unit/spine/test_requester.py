"""Who asked for a perturbation: read from the key it was asked on, which the run's access control checks."""

from __future__ import annotations

import pytest

from arcus.robot_sim import DAEMON
from arcus.runtime.bus.security import GRANTS, perturb_key, requester_of
from arcus.runtime.loop.dataflow import DAEMON as LOOP_DAEMON


class TestRequesterOf:
    def test_each_identity_has_its_own_key_and_the_plain_one_is_the_harness(self) -> None:
        """perturb/<name> is the harness's, perturb/<name>/<identity> that identity's."""
        assert requester_of("perturb/set_battery") == "harness"
        assert requester_of(perturb_key("place_obstacle", "perturber")) == "perturber"
        assert requester_of(perturb_key("remove_obstacle", "harness")) == "harness"

    @pytest.mark.parametrize(
        "key", ["perturb/set_battery/mallory", "perturb/set_battery/*", "perturb/**", "perturb/a/b/c", "sim/ig"]
    )
    def test_a_key_that_names_no_identity_names_no_requester(self, key: str) -> None:
        """Wildcards, unknown identities and other layers are no one's request: the robot refuses them."""
        assert requester_of(key) is None

    def test_only_the_perturber_may_ask_on_the_perturbers_keys(self) -> None:
        """The grants give perturb/*/perturber to the perturber alone and the plain keys to the harness alone, so
        on a secured run the requester the robot reads is proven."""
        askers = {k: {g.identity for g in GRANTS if g.action == "query" and k in g.keys} for k in ("perturb/*",)}
        askers["perturb/*/perturber"] = {g.identity for g in GRANTS if "perturb/*/perturber" in g.keys}
        assert askers == {"perturb/*": {"harness"}, "perturb/*/perturber": {"perturber"}}

    def test_the_robot_watches_the_token_the_daemon_holds(self) -> None:
        """robot_sim.DAEMON is the loop's own liveliness name (the robot does not import the loop)."""
        assert DAEMON == LOOP_DAEMON
