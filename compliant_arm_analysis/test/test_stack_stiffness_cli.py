"""stack_stiffness FILE [--json]: output contract, the paper's example and refusals with exit code 2."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from compliant_arm_analysis.serial_stack import (
    SerialStack,
    Spring,
    move_stack,
    serial_stiffness,
    solve_equilibrium,
)
from compliant_arm_analysis.stack_stiffness import main

PACKAGE_ROOT = Path(__file__).resolve().parents[1]
EXAMPLE_YAML = PACKAGE_ROOT / "examples" / "jung_crane_roberts_2stage.yaml"
EXAMPLE_JSON = PACKAGE_ROOT / "examples" / "jung_crane_roberts_2stage.json"
# Jung, Crane & Roberts, sec 5, as printed
PAPER_K = np.array([[0.0108, -0.0172, -0.0797], [-0.0172, 0.3447, 0.8351], [-0.0997, 0.8251, 2.6567]])
PAPER_W_EXT = np.array([0.01, -0.02, 0.03])


def example_document() -> dict:
    return yaml.safe_load(EXAMPLE_YAML.read_text())


def write(tmp_path: Path, document, name: str = "stack.json") -> Path:
    path = tmp_path / name
    path.write_text(json.dumps(document) if name.endswith(".json") else yaml.safe_dump(document))
    return path


def run_json(capsys, path: Path) -> dict:
    assert main([str(path), "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def refusal(capsys, path: Path) -> str:
    assert main([str(path)]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    return captured.err


# ---------------------------------------------------------------------------------------------------
# Output


def test_json_output_is_exactly_stiffness_and_wrench_of_the_paper(capsys):
    result = run_json(capsys, EXAMPLE_YAML)
    assert set(result) == {"stiffness", "wrench"}
    np.testing.assert_allclose(result["stiffness"], PAPER_K, rtol=0, atol=2e-4)
    np.testing.assert_allclose(result["wrench"], PAPER_W_EXT, rtol=0, atol=5e-5)


def test_yaml_and_json_examples_are_twins(capsys):
    assert run_json(capsys, EXAMPLE_YAML) == run_json(capsys, EXAMPLE_JSON)


def test_text_report_shows_k_wrench_residuals_and_asymmetry(capsys):
    assert main([str(EXAMPLE_YAML)]) == 0
    out = capsys.readouterr().out
    k = run_json(capsys, EXAMPLE_YAML)["stiffness"]
    assert f"{k[2][2]:16.6g}".strip() in out and f"{k[0][2]:16.6g}".strip() in out
    assert "Holding wrench on body 2" in out and "0.00998982, -0.0200223, 0.0299743" in out
    assert "body 1: residual" in out and "(tolerance 0.5%)" in out
    assert "K[2][0] - K[0][2] = -0.0200208   w_y = -0.0200223" in out


def test_adding_a_stage_in_series_adds_compliance(tmp_path, capsys):
    document = example_document()
    full = run_json(capsys, write(tmp_path, document))
    lower = run_json(capsys, write(tmp_path, {"stages": document["stages"][:1]}, "lower.json"))
    # stage 1 alone is loaded by what stage 2 passes down: the same holding wrench (body A balances)
    np.testing.assert_allclose(lower["wrench"], full["wrench"], atol=5e-5)
    compliance_full = np.linalg.inv(full["stiffness"])
    compliance_lower = np.linalg.inv(lower["stiffness"])
    sym = (compliance_full + compliance_full.T) / 2 - (compliance_lower + compliance_lower.T) / 2
    assert np.min(np.linalg.eigvalsh(sym)) > 0  # adding a stage in series adds compliance


def test_three_stage_file_matches_the_library(tmp_path, capsys):
    lower_x, upper_x = (-2.0, 0.0, 2.0), (-0.5, -2.0, 1.5)
    stages = []
    for j in range(3):
        springs = []
        for i, (bx, mx) in enumerate(zip(lower_x, upper_x, strict=True)):
            base, moving = np.array([bx, 2.0 * j]), np.array([mx, 2.0 * j + 2.0])
            springs.append(Spring(1.0 + 0.2 * i, 1.02 * np.hypot(*(moving - base)), base, moving))
        stages.append(tuple(springs))
    load = np.array([0.01, 0.02, 0.03])
    stack = SerialStack(tuple(stages))
    stack = move_stack(stack, solve_equilibrium(stack, load))
    document = {"stages": [{"springs": [{"k": s.stiffness, "free_length": s.free_length,
                                         "base": s.base.tolist(), "moving": s.moving.tolist()} for s in stage]}
                           for stage in stack.stages]}
    result = run_json(capsys, write(tmp_path, document, "three.yaml"))
    np.testing.assert_allclose(result["stiffness"], serial_stiffness(stack), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(result["wrench"], load, atol=1e-10)


def test_help_documents_format_and_units(capsys):
    assert main(["--help"]) == 0
    text = capsys.readouterr().out
    for phrase in ('"stages"', '"springs"', '"free_length"', '"base"', '"moving"', "Stage 1 joins ground",
                   "consistent", "F/L", "--json", "--tolerance"):
        assert phrase in text


@pytest.mark.integration
def test_runs_as_a_module_in_a_subprocess():
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(PACKAGE_ROOT), env.get("PYTHONPATH", "")])
    done = subprocess.run([sys.executable, "-m", "compliant_arm_analysis.stack_stiffness", str(EXAMPLE_JSON),
                           "--json"], capture_output=True, text=True, env=env, timeout=60, check=False)
    assert done.returncode == 0, done.stderr
    np.testing.assert_allclose(json.loads(done.stdout)["stiffness"], PAPER_K, rtol=0, atol=2e-4)
    bad = subprocess.run([sys.executable, "-m", "compliant_arm_analysis.stack_stiffness", "no/such/file.yaml"],
                         capture_output=True, text=True, env=env, timeout=60, check=False)
    assert bad.returncode == 2 and "no/such/file.yaml: cannot read file" in bad.stderr


# ---------------------------------------------------------------------------------------------------
# Refusals


def test_zero_length_spring_is_named(tmp_path, capsys):
    document = example_document()
    spring = document["stages"][1]["springs"][2]
    spring["moving"] = list(spring["base"])
    err = refusal(capsys, write(tmp_path, document))
    assert "stage 2 spring 3: base and moving points coincide (zero length)" in err


def test_unbalanced_body_is_named_with_its_share(tmp_path, capsys):
    document = example_document()
    document["stages"][0]["springs"][0]["k"] = 0.4  # spring 1 doubled: body A no longer balances
    err = refusal(capsys, write(tmp_path, document))
    assert "body 1 is not in equilibrium: residual force" in err and "(tolerance 0.5%)" in err
    assert main([str(write(tmp_path, document)), "--tolerance", "100"]) == 0  # looser tolerance accepts it


def test_parallel_stage_is_refused(tmp_path, capsys):
    springs = [{"k": 1.0, "free_length": 1.0, "base": [x, 0.0], "moving": [x, 1.0]} for x in (0.0, 1.0, 2.0)]
    err = refusal(capsys, write(tmp_path, {"stages": [{"springs": springs}]}))
    assert "stage 1: all its springs are parallel" in err


@pytest.mark.parametrize("edit, message", [
    (lambda d: d["stages"][1]["springs"][0].pop("k"),
     "stages[1].springs[0] (stage 2 spring 1): missing key 'k'"),
    (lambda d: d["stages"][0]["springs"][2].update(free_length="5 cm"),
     "stages[0].springs[2] (stage 1 spring 3).free_length: expected a number, got a string"),
    (lambda d: d["stages"][0]["springs"][1].update(base=[1.5]),
     "stages[0].springs[1] (stage 1 spring 2).base: expected [x, y], got [1.5]"),
    (lambda d: d["stages"][0]["springs"][1].update(moving=[1.5, True]),
     "stages[0].springs[1] (stage 1 spring 2).moving[1]: expected a number, got a boolean"),
    (lambda d: d["stages"][1]["springs"][0].update(damping=1.0),
     "unknown key 'damping'"),
    (lambda d: d["stages"][1].update(springs=[]),
     "stages[1] (stage 2).springs: expected a non-empty list, got an empty list"),
    (lambda d: d.pop("stages"),
     "file: missing key 'stages'"),
    (lambda d: d["stages"][0]["springs"][0].update(k=-0.2),
     "stage 1 spring 1: k must be positive"),
])
def test_bad_documents_name_the_key(tmp_path, capsys, edit, message):
    document = example_document()
    edit(document)
    assert message in refusal(capsys, write(tmp_path, document))


def test_unreadable_and_malformed_files(tmp_path, capsys):
    assert "cannot read file" in refusal(capsys, tmp_path / "missing.yaml")
    broken = tmp_path / "broken.json"
    broken.write_text('{"stages": [')
    assert "broken.json: not valid JSON" in refusal(capsys, broken)
    scalar = tmp_path / "scalar.yaml"
    scalar.write_text("42\n")
    assert "file: expected a mapping with 'stages', got a number" in refusal(capsys, scalar)
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert 'the file is empty; expected a mapping with a "stages" list' in refusal(capsys, empty)


def test_usage_error_exits_2(capsys):
    assert main([]) == 2
    assert "FILE" in capsys.readouterr().err
