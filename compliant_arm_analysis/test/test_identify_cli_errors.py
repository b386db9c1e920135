"""identify and stack_stiffness refuse bad input with one line on stderr and exit code 2, never a
traceback: named cases from the bug reports, then hypothesis driving both CLIs with hostile argument
vectors and file contents (in process, through main(argv)), then a few real runs of the executables."""
from __future__ import annotations

import contextlib
import io
import json
import math
import subprocess
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compliant_arm_analysis.identify import main as identify_main
from compliant_arm_analysis.stack_stiffness import main as stack_main

ROOT = Path(__file__).resolve().parents[2]
SAMPLE_BAG = ROOT / "bags" / "table1_experiment_1"
SAMPLE_MCAP = SAMPLE_BAG / "table1_experiment_1_0.mcap"
SWEEP_BAG = ROOT / "bags" / "sweep_limb_1_clamped"
STACK_EXAMPLE = ROOT / "compliant_arm_analysis" / "examples" / "jung_crane_roberts_2stage.yaml"


def run(main, argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in argv])
        except SystemExit as exc:  # would be a bug: main returns its status
            code = f"SystemExit({exc.code})"
    return code, out.getvalue(), err.getvalue()


def assert_one_line_refusal(code, err: str, *phrases: str) -> None:
    assert code == 2, (code, err)
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, lines
    for phrase in phrases:
        assert phrase in lines[0], (phrase, lines[0])


@pytest.fixture(scope="module")
def short_bag(tmp_path_factory) -> Path:
    """The chunks of the first 6 s of a Table 1 sample bag (its limb states start after a second or two),
    cut off as after a crash: identifiable."""
    from mcap.reader import make_reader

    with open(SAMPLE_MCAP, "rb") as f:
        chunks = sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
    start = chunks[0].message_start_time
    cut = next(c for c in chunks if c.message_start_time >= start + 6_000_000_000)
    path = tmp_path_factory.mktemp("short") / "short.mcap"
    path.write_bytes(SAMPLE_MCAP.read_bytes()[:cut.chunk_start_offset])
    return path


# ------------------------------------------------------------------------------ named cases

def test_out_onto_a_file_under_a_file_unwritable_or_empty(tmp_path, short_bag):
    afile = tmp_path / "afile"
    afile.write_text("x")
    for out, phrase in [(afile, "is a file, not a folder"), (afile / "sub", "is a file, so no folder can be made"),
                        ("/proc/identify_report", "cannot create it"), ("", "--out is empty")]:
        code, stdout, err = run(identify_main, [short_bag, "--out", out])
        assert_one_line_refusal(code, err, phrase)
        assert stdout == ""


@pytest.mark.parametrize("argv, phrase", [
    (["--settle-time", "nan"], "argument --settle-time: expected a finite number >= 0, got 'nan'"),
    (["--settle-time", "-1"], "argument --settle-time"),
    (["--k-des", "-5"], "argument --k-des: expected a finite number > 0, got '-5'"),
    (["--k-des", "nan"], "argument --k-des: expected a finite number > 0, got 'nan'"),
    (["--k-des", "inf"], "argument --k-des"),
    (["--min-motion", "1", "nan", "1"], "argument --min-motion"),
    (["--decimate", "0"], "argument --decimate: expected an integer >= 1"),
    (["--frequency-response", "4"], "argument --frequency-response"),
    (["--no-such-flag"], "unrecognized arguments: --no-such-flag"),
])
def test_bad_numbers_and_flags(short_bag, argv, phrase):
    assert_one_line_refusal(*run(identify_main, [short_bag, *argv])[::2], phrase)


def test_an_empty_bag_path_is_not_the_current_folder():
    assert_one_line_refusal(*run(identify_main, [""])[::2], "the bag path is empty")


def test_frequency_response_on_a_bag_without_a_sweep_is_an_error_naming_the_motion():
    code, out, err = run(identify_main, [SAMPLE_BAG, "--frequency-response", "1"])
    assert_one_line_refusal(code, err, "no single limb is driven in this bag, so it is not a sweep",
                            "mm rms")
    assert out == ""


def test_a_sweep_says_why_it_is_not_a_segment_once():
    code, out, err = run(identify_main, [SWEEP_BAG])
    assert code == 0, err
    assert (out + err).count("too little motion") == 1, out + err
    assert "limb 1 sweep: servo -90° at" in out


def test_k_des_never_puts_nan_into_strict_json(tmp_path):
    code, out, err = run(identify_main, [SWEEP_BAG, "--json", "--k-des", "350"])
    assert code == 0, err
    doc = json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in --json output"))
    assert doc["frequency_response"]["model"]["k_des"] == 350.0


def test_garbage_metadata_is_named_and_the_files_are_still_read(tmp_path, short_bag):
    folder = tmp_path / "bag"
    folder.mkdir()
    (folder / "bag_0.mcap").write_bytes(short_bag.read_bytes())
    (folder / "metadata.yaml").write_text(": : [not yaml")
    code, out, err = run(identify_main, [folder, "--json"])
    assert code == 0, err
    assert "metadata.yaml is not rosbag2 metadata" in err and json.loads(out)["segments"]


def test_mcap_files_metadata_does_not_list_are_named_not_joined(tmp_path):
    folder = tmp_path / "bag"
    folder.mkdir()
    for name in ("metadata.yaml", "table1_experiment_1_0.mcap"):
        (folder / name).write_bytes((SAMPLE_BAG / name).read_bytes())
    (folder / "table1_experiment_1_1.mcap").write_bytes(SAMPLE_MCAP.read_bytes())  # a stray copy
    code, out, err = run(identify_main, [folder, "--json"])
    assert code == 0, err
    assert "table1_experiment_1_1.mcap not listed in metadata.yaml, so not read" in err
    reference = json.loads(run(identify_main, [SAMPLE_BAG, "--json"])[1])
    assert json.loads(out)["segments"][0]["samples"] == reference["segments"][0]["samples"]


def test_stack_stiffness_empty_yaml_says_what_is_expected(tmp_path):
    empty = tmp_path / "empty.yaml"
    empty.write_text("")
    assert_one_line_refusal(*run(stack_main, [empty])[::2], 'expected a mapping with a "stages" list')
    assert_one_line_refusal(*run(stack_main, [STACK_EXAMPLE, "--tolerance", "nan"])[::2], "argument --tolerance")


# ------------------------------------------------------------------------- hostile input, property

HOSTILE_NUMBERS = ["nan", "-nan", "inf", "-inf", "1e308", "-1e308", "0", "-0", "-5", "1e-320", "", " ", "abc",
                   "0x10", "1_000", "5", "0.5", "2", "1e400", "--json"]


VALID_VALUES = {"--settle-time": ["0", "0.5", "1"], "--k-des": ["300", "1e3"], "--decimate": ["1", "2", "7"],
                "--frequency-response": ["auto", "1"], "--min-motion": ["1e-5"]}


def _identify_argv(bag: str, extra_paths: dict[str, str]) -> st.SearchStrategy[list[str]]:
    """A bag (mostly the identifiable one) and options, each with a valid or a hostile value."""
    hostile = st.sampled_from(HOSTILE_NUMBERS + ["4", *extra_paths.values()])
    configs = [p for k, p in extra_paths.items() if k.startswith("config")]

    def option(flag: str) -> st.SearchStrategy[list[str]]:
        if flag in ("--json", "--no-damping", "--no-html", "--bogus", "-x"):
            return st.just([flag])
        if flag == "--min-motion":
            return st.lists(st.one_of(st.sampled_from(VALID_VALUES[flag]), hostile), min_size=0, max_size=4).map(
                lambda v: [flag, *v])
        valid = configs if flag == "--config" else VALID_VALUES.get(flag, [])
        return (st.sampled_from(valid) if valid else hostile).flatmap(
            lambda v: st.sampled_from([[flag, v], [flag, v], [flag]])) if valid else hostile.map(lambda v: [flag, v])

    flags = ["--settle-time", "--k-des", "--decimate", "--min-motion", "--frequency-response", "--config", "--out",
             "--json", "--no-damping", "--no-html", "--bogus", "-x"]
    options = st.lists(st.sampled_from(flags).flatmap(
        lambda f: st.one_of(option(f), hostile.map(lambda v: [f, v]))), max_size=4)
    bags = st.one_of(st.just(bag), st.just(bag), st.sampled_from(list(extra_paths.values())))
    return st.tuples(bags, options).map(lambda t: [t[0], *(x for o in t[1] for x in o)])


@pytest.fixture(scope="module")
def hostile_paths(tmp_path_factory, short_bag) -> dict[str, str]:
    """Paths a user might pass by mistake: a file, under a file, a folder of garbage, broken configs."""
    root = tmp_path_factory.mktemp("hostile")
    (root / "afile").write_text("not a folder")
    (root / "garbage.mcap").write_bytes(bytes(range(256)) * 40)
    (root / "stub.mcap").write_bytes(short_bag.read_bytes()[:100])
    (root / "empty.mcap").write_bytes(b"")
    folder = root / "folder"
    folder.mkdir()
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: {relative_file_paths: [gone.mcap]}")
    (root / "config.yaml").write_text("arm: [1, 2")
    (root / "config2.yaml").write_text("/**: {ros__parameters: {arm: {geometry: 5}}}")
    (root / "config3.yaml").write_text("/**: {ros__parameters: {arm: {spring_stiffness: [1, .nan]}}}")
    (root / "config4.yaml").write_text("/**: {ros__parameters: {arm: {free_length: x, stroke: []}}}")
    return {"file": str(root / "afile"), "under": str(root / "afile" / "x"), "garbage": str(root / "garbage.mcap"),
            "stub": str(root / "stub.mcap"), "empty": str(root / "empty.mcap"), "folder": str(folder),
            "proc": "/proc/identify_x", "config": str(root / "config.yaml"), "config2": str(root / "config2.yaml"),
            "config3": str(root / "config3.yaml"), "config4": str(root / "config4.yaml")}


def test_identify_never_leaks_a_traceback(short_bag, hostile_paths):
    @settings(max_examples=120, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(_identify_argv(str(short_bag), hostile_paths))
    def check(argv):
        if "--out" in argv and argv[argv.index("--out") + 1:argv.index("--out") + 2] not in (
                [p] for k, p in hostile_paths.items() if k in ("file", "under", "proc")):
            argv = [a for a in argv if a != "--out"]  # a valid --out writes plots: slow, tested elsewhere
        code, out, err = run(identify_main, argv)
        OUTCOMES.append(code)
        assert code in (0, 2), (argv, code, err)
        assert "Traceback" not in err
        if code:
            errors = [line for line in err.splitlines() if line]
            assert len(errors) == 1 and errors[0].startswith("identify: error: "), (argv, err)
        elif "--json" in argv:
            json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in --json output"))

    check()
    assert OUTCOMES.count(0) >= 5 and OUTCOMES.count(2) >= 50, "the examples must reach both outcomes"


OUTCOMES: list = []
_numbers = st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.integers(-10**400, 10**400),
                     st.sampled_from([0, -1, 1e308, 5e-324, 0.2, 5.0]))
_leaf = st.one_of(st.none(), st.booleans(), _numbers, st.text(max_size=5))
_point = st.one_of(st.lists(_numbers, min_size=0, max_size=3), _leaf)
_spring = st.fixed_dictionaries({}, optional={"k": st.one_of(_numbers, _leaf), "free_length": _numbers,
                                              "base": _point, "moving": _point, "extra": _leaf})
_stack = st.one_of(
    st.fixed_dictionaries({"stages": st.lists(st.fixed_dictionaries({"springs": st.lists(_spring, max_size=4)}),
                                              max_size=3)}),
    st.recursive(_leaf, lambda kids: st.one_of(st.lists(kids, max_size=3),
                                               st.dictionaries(st.text(max_size=6), kids, max_size=3)),
                 max_leaves=8))


def _as_text(document, form: str) -> str:
    if form == "json":
        try:
            return json.dumps(document)  # NaN and Infinity tokens included: json.loads reads them
        except (ValueError, OverflowError):
            return "{"
    return yaml.safe_dump(document) if form == "yaml" else str(document)


def test_stack_stiffness_never_leaks_a_traceback(tmp_path_factory):
    root = tmp_path_factory.mktemp("stacks")

    @settings(max_examples=300, deadline=None, derandomize=True)
    @given(_stack, st.sampled_from(["json", "yaml", "raw"]),
           st.lists(st.sampled_from(["--json", "--tolerance", *HOSTILE_NUMBERS, "--bogus"]), max_size=4))
    def check(document, form, flags):
        path = root / f"stack.{'json' if form == 'json' else 'yaml'}"
        path.write_text(_as_text(document, form))
        code, out, err = run(stack_main, [path, *flags])
        assert code in (0, 2), (document, flags, code, err)
        assert "Traceback" not in err
        if code:
            assert len(err.strip().splitlines()) == 1, err
        elif "--json" in flags:
            doc = json.loads(out, parse_constant=lambda c: pytest.fail(f"{c} in --json output"))
            assert all(math.isfinite(v) for row in doc["stiffness"] for v in row)

    check()


# ------------------------------------------------------------------------------ real processes

@pytest.mark.integration
@pytest.mark.parametrize("name, argv, phrase", [
    ("identify", ["--settle-time", "nan", str(SAMPLE_BAG)], "argument --settle-time"),
    ("identify", [str(SAMPLE_BAG), "--out", "/proc/identify_x"], "cannot create it"),
    ("identify", ["/nonexistent.mcap"], "no such bag file"),
    ("stack_stiffness", ["/nonexistent.yaml"], "cannot read file"),
    ("stack_stiffness", [str(STACK_EXAMPLE), "--tolerance", "-1"], "argument --tolerance"),
])
def test_the_executables_refuse_on_one_line(name, argv, phrase):
    import suite_processes  # tools/ is on pytest's pythonpath

    result = subprocess.run([str(suite_processes.executable_path(name)), *argv], capture_output=True, text=True,
                            timeout=60, check=False)
    assert_one_line_refusal(result.returncode, result.stderr, phrase)
