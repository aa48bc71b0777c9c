"""Messages blame the key the user set (issue 21, item 9): an MPC gear in a sensitivity study was
told to "remove control_interval", a key it never set (lqr and mpc are sampled by their nature);
a state-feedback gear that was given a control_interval is still told to remove it."""
import pytest

K_ROW = "[0, 0, 0, 0, 0, 0, 5e4, 0, 0, 0, 0, 0]"
BODY = ("runway: {type: bumps, bumps: [{position: 5, length: 2, height: 0.01}]}\nsimulation: {duration: 1.0}\n"
        "sensitivity: {method: local, parameters: [ks2], metrics: [a_w_z]}\n")


@pytest.mark.parametrize("gear, key, fragment", [
    ("{type: mpc}", "gear.type", "mpc is a sampled law"),
    ("{type: lqr}", "gear.type", "lqr is a sampled law"),
    (f"{{type: state_feedback, K: [{K_ROW}, {K_ROW}, {K_ROW}], control_interval: 0.004}}", "gear.control_interval",
     "remove control_interval"),
])
def test_a_sampled_law_in_a_sensitivity_study_blames_what_was_set(tmp_path, cli, gear, key, fragment):
    path = tmp_path / "s.yaml"
    path.write_text(f"kind: sensitivity\ngear: {gear}\n" + BODY)
    code, out, err = cli("validate", path)
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f": {key}: " in err and fragment in err, err
    if key == "gear.type":
        assert "remove control_interval" not in err
