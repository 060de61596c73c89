"""The method registry (energyaction.methods): one source for every method's make-up."""
import pytest

from energyaction import energy, methods
from energyaction.eval.report import METHOD_LABELS, method_label
from energyaction.experiment import ExperimentConfig


def test_registry_lists_the_paper_methods_in_table_order():
    assert methods.names() == ("joint", "independent", "ecompose", "ecompose_temporal", "ecompose_spatial", "full",
                               "full_alg1", "full_alg2")
    assert list(METHOD_LABELS) == list(methods.names())
    assert METHOD_LABELS["ecompose"] == "E-Compose" == method_label("ecompose")
    full = methods.get("full")
    assert full.field == "guided" and full.prior and full.terms == energy.TERM_NAMES and full.algorithm == 0
    assert methods.get("ecompose_temporal").terms == energy.TEMPORAL_TERMS
    assert methods.get("ecompose_spatial").term_indices == (4, 5)
    assert methods.get("independent").flow_steps_key == "independent"
    assert methods.get("ecompose").flow_steps_key == "composed"
    assert [methods.get(m).algorithm for m in ("full_alg1", "full_alg2")] == [1, 2]


def test_kind_swaps_and_unknown_names():
    swap = methods.get("full[ddpm+flow]")
    assert swap.kinds == ("ddpm", "flow") and swap.terms == methods.get("full").terms
    assert methods.method_kinds("full[ddim+ddpm]") == ("ddim", "ddpm")
    assert methods.method_kinds("joint", "ddim") == ("ddim", "ddim")
    assert method_label("full[ddpm+flow]") == "full[ddpm+flow]"
    for bad in ("full[vae+flow]", "joint[ddpm+flow]", "fulll", "", None):
        with pytest.raises(ValueError, match="methods: unknown method"):
            methods.check_method(bad)
    with pytest.raises(ValueError, match="kind: expected one of"):
        methods.method_kinds("full", "vae")


def test_what_stage2_trains_follows_the_registry():
    def needs(ms):
        s = ExperimentConfig(bimanual_tasks=["coordinated_lift_ball"], methods=ms).stage2(0)
        return s.joint, s.coordination, s.calibrate
    assert needs(["joint"]) == (True, False, False)
    assert needs(["independent", "ecompose"]) == (False, False, False)
    assert needs(["ecompose_spatial"]) == (False, True, False)
    assert needs(["full_alg2"]) == (False, True, True)


def test_spec_checks_and_registration():
    with pytest.raises(ValueError, match="terms: expected distinct names"):
        methods.MethodSpec("x", "X", "guided", terms=("velocity", "nope"))
    with pytest.raises(ValueError, match="terms: a guided method needs"):
        methods.MethodSpec("x", "X", "guided")
    with pytest.raises(ValueError, match="algorithm: Algorithms 1-2 run on a guided field"):
        methods.MethodSpec("x", "X", "composed", algorithm=1)
    with pytest.raises(ValueError, match="field: expected one of"):
        methods.MethodSpec("x", "X", "mixture")
    with pytest.raises(ValueError, match="already registered"):
        methods.register(methods.MethodSpec("full", "Full", "guided", terms=("ee",)))
    spec = methods.register(methods.MethodSpec("ecompose_ee_test", "E-Compose + ee (test)", "guided", terms=("ee",)))
    try:
        assert methods.get("ecompose_ee_test") is spec and "ecompose_ee_test" in METHOD_LABELS
        assert methods.check_method("ecompose_ee_test") == "ecompose_ee_test"
        cfg = ExperimentConfig(bimanual_tasks=["coordinated_lift_ball"], methods=["ecompose_ee_test"])
        assert cfg.stage2(0).coordination
    finally:
        methods.unregister("ecompose_ee_test")
    assert "ecompose_ee_test" not in methods.names()
    with pytest.raises(ValueError, match="no registered method"):
        methods.unregister("ecompose_ee_test")
