"""One source per parameter set: the tables agree with the dataclasses, the config and
scenario files and the README tables; a scenario is validated in full before anything runs."""

import dataclasses
import re
from pathlib import Path

import pytest
import yaml

from fault_injector import faults
from fault_injector import injector as fi
from ftc_analysis.headless import NODE_TABLES, Scenario
from ftc_common import parameters as P
from ftc_common.parameters import NODE_ONLY, Param
from ftc_controller import law
from ftc_observers import pipeline as obs
from puma_sim import plant as ps

ROOT = Path(__file__).resolve().parents[2]
CONFIGS = sorted(ROOT.glob("src/*/config/*.yaml"))
SCENARIOS = sorted(ROOT.glob("src/ftc_analysis/scenarios/*.yaml"))
PAPER_SCENARIO = ROOT / "src/ftc_analysis/scenarios/paper_scenario.yaml"
#: Each core's parameter dataclass and the table it is built from.
DATACLASSES = (
    (ps.PlantParams, ps.NODE_PARAMETERS),
    (obs.ObserverParams, obs.NODE_PARAMETERS),
    (law.ControllerParams, law.NODE_PARAMETERS),
    (faults.FaultSpec, fi.FAULT_PARAMETERS),
)
#: The tables docs/parameters.md holds, one per node (the package READMEs link there).
README_TABLES = {
    "docs/parameters.md": [
        "puma_sim.plant.NODE_PARAMETERS",
        "fault_injector.injector.NODE_PARAMETERS",
        "fault_injector.injector.FAULT_PARAMETERS",
        "ftc_observers.pipeline.NODE_PARAMETERS",
        "ftc_controller.law.NODE_PARAMETERS",
        "ftc_recording.recorder_parameters.NODE_PARAMETERS",
    ],
}


def validate(document=None, **overrides):
    return P.validate_scenario(document or {}, NODE_TABLES, overrides)


def refused(match, document=None, **overrides):
    with pytest.raises(ValueError, match=match) as err:
        validate(document, **overrides)
    return str(err.value)


# --- the tables agree with the rest ---------------------------------------------------------


@pytest.mark.parametrize("cls, table", DATACLASSES, ids=[c.__name__ for c, _ in DATACLASSES])
def test_every_dataclass_field_has_a_table_entry_with_the_same_default(cls, table):
    P.check_dataclass(cls, table)
    fields = {f.name for f in dataclasses.fields(cls)}
    used = {p.field_path.split(".")[0] for p in table if p.field_path is not None}
    assert used == fields
    assert P.build(cls, table) == cls()


def test_check_dataclass_finds_each_disagreement():
    @dataclasses.dataclass
    class Core:
        gain: float = 2.0
        rate_s: float = 0.5

    good = (
        Param("gain", 2.0, "g", units="1"),
        Param("rate", 2.0, "r", units="Hz", field="rate_s", convert=P.period),
        Param("timeout", 1.0, "t", units="s", field=NODE_ONLY),
    )
    P.check_dataclass(Core, good)
    assert P.build(Core, good, {"gain": 3, "rate": 4.0}) == Core(3.0, 0.25)
    with pytest.raises(ValueError, match="table entry extra has no field extra"):
        P.check_dataclass(Core, good + (Param("extra", 1.0, "x", units="1"),))
    with pytest.raises(ValueError, match="field Core.gain has no table entry"):
        P.check_dataclass(Core, good[1:])
    with pytest.raises(ValueError, match="Core.gain defaults to 2.0, its table entry gain to 3.0"):
        P.check_dataclass(Core, (Param("gain", 3.0, "g", units="1"),) + good[1:])


def test_nested_dataclass_fields_are_reached_by_dotted_paths():
    p = law.params_from_values({"q0": [0, 0.1, 0.2], "traj_frequency": [0.5, 0.5, 0.5]})
    assert p.trajectory.q0 == (0.0, 0.1, 0.2) and p.trajectory.frequency == (0.5, 0.5, 0.5)
    assert p.trajectory.amplitude == law.ControllerParams().trajectory.amplitude


@pytest.mark.parametrize("node", list(NODE_TABLES))
def test_every_table_entry_is_complete(node):
    table = NODE_TABLES[node]
    names = [p.name for p in table]
    assert len(names) == len(set(names)), f"{node}: a name twice"
    for p in table:
        assert p.description.strip(), f"{node}.{p.name}: no description"
        if p.type in ("double", "integer", "double[]", "integer[]"):
            assert p.units, f"{node}.{p.name}: no units"
        assert P.check(p, p.default) == (list(p.default) if p.type.endswith("[]") else p.default)


def test_a_number_without_units_or_a_bad_default_is_refused_when_the_table_is_made():
    with pytest.raises(ValueError, match="needs its units"):
        Param("gain", 1.0, "g")
    with pytest.raises(ValueError, match="below its minimum"):
        Param("gain", -1.0, "g", 0.0, 1.0, units="1")
    with pytest.raises(ValueError, match="must not be empty"):
        Param("joints", [], "j", units="1")


@pytest.mark.parametrize("path", CONFIGS + SCENARIOS, ids=lambda p: p.name)
def test_config_and_scenario_files_name_only_table_parameters_with_valid_values(path):
    document = P.read_yaml(path)
    assert document, f"{path} is empty"
    P.validate_scenario(document, NODE_TABLES)  # raises naming section.parameter


@pytest.mark.parametrize("path", CONFIGS, ids=lambda p: p.name)
def test_package_config_values_are_the_table_defaults_unless_the_file_says_why(path):
    document = P.read_yaml(path)
    lines = path.read_text().splitlines()
    for key in document:
        node = key.strip("/")
        table = {p.name: p for p in NODE_TABLES[node]}
        for name, value in P.section_parameters(document, key).items():
            p = table[name]
            if P.check(p, value) == P.check(p, p.default):
                continue
            line = next(x for x in lines if re.match(rf"\s*{re.escape(name)}\s*:", x))
            comment = line.partition("#")[2]
            assert "default" in comment, (
                f"{path.name}: {node}.{name} = {value!r}, not the default {p.default!r}, "
                "and its comment does not say why"
            )


def test_readme_tables_are_what_the_generator_writes():
    files = P.doc_files(ROOT)
    for readme, refs in README_TABLES.items():
        text = (ROOT / readme).read_text()
        assert ROOT / readme in files
        assert [m["ref"] for m in P.MARKER.finditer(text)] == refs, readme
    for f in files:
        assert P.render_docs(f.read_text()) == f.read_text(), (
            f"{f.relative_to(ROOT)} is stale: run python -m ftc_common.parameters docs"
        )


def test_docs_command_rewrites_a_stale_table_and_check_reports_it(tmp_path, capsys):
    doc = tmp_path / "README.md"
    doc.write_text(
        "# x\n<!-- parameters: puma_sim.plant.NODE_PARAMETERS -->\n| old |\n<!-- end -->\nafter\n"
    )
    assert P.main(["docs", "--check", "--root", str(tmp_path)]) == 1
    assert "stale: README.md" in capsys.readouterr().out
    assert "| old |" in doc.read_text()  # --check changes nothing
    assert P.main(["docs", "--root", str(tmp_path)]) == 0
    text = doc.read_text()
    assert "| `internal_step` | double | `0.0001` | [1e-6, 0.1] | s |" in text
    assert text.endswith("<!-- end -->\nafter\n")
    assert P.main(["docs", "--check", "--root", str(tmp_path)]) == 0


# --- a scenario validated in full -----------------------------------------------------------


def test_the_paper_scenario_resolves_with_every_default_filled_in():
    values = P.load_scenario(PAPER_SCENARIO, NODE_TABLES)
    assert set(values) == set(NODE_TABLES)
    assert values["ftc_observers"]["nn_k"] == [1.2, 1.2, 1.2]  # the file's
    assert values["ftc_observers"]["diag_floor"] == 0.1  # the table's default
    assert values["fault_injector"]["fault.joints"] == [2, 3]


def test_unknown_section_is_refused_with_a_suggestion():
    msg = refused(
        "ftc_observer: unknown section; did you mean ftc_observers?",
        {"ftc_observer": {"ros__parameters": {"alpha": 12.0}}},
    )
    assert "ftc_observers" in msg
    refused("plant: unknown section$", {"plant": {"ros__parameters": {}}})


def test_unknown_parameter_is_refused_naming_section_and_parameter():
    refused(
        r"^ftc_controller\.nosuch: unknown parameter of ftc_controller$",
        {"ftc_controller": {"ros__parameters": {"nosuch": 1.0}}},
    )
    refused(r"^ftc_controller\.nosuch: unknown parameter", ftc_controller={"nosuch": 1.0})


def test_misspelt_parameter_is_refused_with_a_suggestion():
    refused(
        r"ftc_observers\.filter_time_constnat: unknown parameter of ftc_observers; "
        r"did you mean filter_time_constant\?",
        {"ftc_observers": {"ros__parameters": {"filter_time_constnat": 0.002}}},
    )
    refused("puma_sim.uncertainty: .*did you mean uncertainty_scale", puma_sim={"uncertainty": 0})


def test_an_int_where_a_float_is_expected_becomes_a_float():
    v = validate(
        {"puma_sim": {"ros__parameters": {"rate": 1000}}}, puma_sim={"uncertainty_scale": 0}
    )
    assert v["puma_sim"]["rate"] == 1000.0 and isinstance(v["puma_sim"]["rate"], float)
    scale = v["puma_sim"]["uncertainty_scale"]
    assert scale == 0.0 and isinstance(scale, float)
    assert ps.params_from_values(v["puma_sim"]).uncertainty_scale == 0.0


def test_a_list_of_ints_where_floats_are_expected_becomes_floats():
    kp = validate(ftc_controller={"kp": [50, 50, 50]})["ftc_controller"]["kp"]
    assert kp == [50.0, 50.0, 50.0] and all(isinstance(x, float) for x in kp)


def test_out_of_range_is_refused():
    refused(r"^puma_sim\.rate = 0\.5 is below its minimum 1$", puma_sim={"rate": 0.5})
    refused(
        r"^ftc_controller\.kp = .* is above its maximum 1e6$", ftc_controller={"kp": [1e7] * 3}
    )
    refused(
        r"fault_injector\.fault\.joints = \[0, 2\] is below",
        fault_injector={"fault.joints": [0, 2]},
    )
    refused(
        "ftc_controller.mode = 'pid': must be one of ctc, ctc_nn, ftc",
        ftc_controller={"mode": "pid"},
    )


def test_wrong_list_length_is_refused():
    refused(
        r"^ftc_controller\.kv must have 3 values \(one per joint of the robot\), got 2",
        ftc_controller={"kv": [20.0, 20.0]},
    )
    refused(r"^ftc_observers\.rho must have 4 values", ftc_observers={"rho": [5.0, 0.03, 5.0]})
    refused(r"^ftc_controller\.kp must be a list", ftc_controller={"kp": 100.0})


def test_bool_for_a_float_is_refused():
    refused(r"^puma_sim\.noise_std must be a number, got True$", puma_sim={"noise_std": True})
    refused(
        r"^ftc_controller\.kp must be a list of numbers", ftc_controller={"kp": [True, 1.0, 1.0]}
    )
    refused(r"^puma_sim\.autostart must be true or false, got 1$", puma_sim={"autostart": 1})


def test_string_for_a_number_is_refused():
    refused(r"^puma_sim\.rate must be a number, got '1000'$", puma_sim={"rate": "1000"})
    refused(
        r"^ftc_observers\.hidden must be an integer, got '20'$", ftc_observers={"hidden": "20"}
    )
    refused(
        r"^ftc_observers\.weights_file must be a string, got 0$", ftc_observers={"weights_file": 0}
    )


def test_float_for_an_int_is_refused():
    refused(
        r"^ftc_observers\.hidden must be an integer, got 20\.0$", ftc_observers={"hidden": 20.0}
    )
    refused(
        r"fault\.joints must be a list of integers", fault_injector={"fault.joints": [2.0, 3.0]}
    )


def test_every_error_is_reported_at_once():
    msg = refused(
        "unknown section",
        {
            "ftc_controler": {"ros__parameters": {}},
            "puma_sim": {"ros__parameters": {"rate": "fast", "nosuch": 1}},
        },
    )
    assert "ftc_controler: unknown section" in msg
    assert "puma_sim.rate must be a number" in msg
    assert "puma_sim.nosuch: unknown parameter of puma_sim" in msg


def test_section_keys_and_wildcards_as_rcl_reads_them():
    document = {
        "/**": {"ros__parameters": {"rate": 500.0, "timing": "realtime"}},
        "/ftc_observers": {"ros__parameters": {"rate": 250.0}},
        "fault_injector": {"ros__parameters": {"fault": {"onset": 3, "joints": [1]}}},
    }
    v = validate(document)
    assert v["puma_sim"]["rate"] == 500.0 and v["puma_sim"]["timing"] == "realtime"
    assert v["ftc_observers"]["rate"] == 250.0  # the node's own section wins over /**
    assert v["ftc_controller"] == P.resolve(law.NODE_PARAMETERS)  # declares neither
    assert v["fault_injector"]["fault.onset"] == 3.0 and v["fault_injector"]["fault.joints"] == [1]
    refused(
        r"/\*\*\.nosuch: unknown parameter of any node",
        {"/**": {"ros__parameters": {"nosuch": 1}}},
    )
    refused("must hold exactly one key, ros__parameters", {"puma_sim": {"rate": 1000.0}})
    refused(
        r"^ftc_controller\.kpp: unknown parameter of ftc_controller; did you mean kp\?$",
        {"/ftc_controller": {"ros__parameters": {"kpp": [1.0, 1.0, 1.0]}}},
    )


def test_scenario_load_refuses_a_bad_file_naming_it(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("ftc_controller:\n  ros__parameters:\n    kpp: [50, 50, 50]\n")
    with pytest.raises(ValueError, match=r"bad\.yaml: ftc_controller\.kpp: .*did you mean kp\?"):
        Scenario.load(bad)
    sc = Scenario.load(
        None, {"ftc_controller": {"kp": [50, 50, 50]}, "puma_sim": {"uncertainty_scale": 0}}
    )
    assert sc.controller["kp"] == [50.0] * 3 and sc.plant["uncertainty_scale"] == 0.0


# --- the resolved file the nodes get ----------------------------------------------------------


def test_write_scenario_writes_floats_as_floats_and_reads_back_the_same(tmp_path):
    values = validate(
        P.read_yaml(PAPER_SCENARIO),
        ftc_controller={"kp": [50, 50, 50]},
        puma_sim={"uncertainty_scale": 0, "internal_step": 1e-6},
        ftc_observers={"weights_file": "10"},
    )
    path = P.write_scenario(values, tmp_path / "resolved.yaml", header="resolved")
    text = path.read_text()
    assert text.startswith("# resolved\n")
    assert "kp: [50.0, 50.0, 50.0]" in text
    assert re.search(r"uncertainty_scale: 0\.0\n", text)
    assert "weights_file: '10'" in text  # a string that looks like a number stays a string
    assert P.load_scenario(path, NODE_TABLES) == values
    raw = yaml.safe_load(text)["puma_sim"]["ros__parameters"]
    assert isinstance(raw["internal_step"], float) and isinstance(raw["noise_seed"], int)


def test_write_scenario_with_tables_types_unresolved_values(tmp_path):
    path = P.write_scenario(
        {"ftc_controller": {"kv": [20, 20, 20]}}, tmp_path / "s.yaml", tables=NODE_TABLES
    )
    assert "kv: [20.0, 20.0, 20.0]" in path.read_text()
    with pytest.raises(ValueError, match=r"ftc_controller\.kv must have 3 values"):
        P.write_scenario({"ftc_controller": {"kv": [20]}}, tmp_path / "t.yaml", tables=NODE_TABLES)


@pytest.mark.node
def test_rcl_loads_the_written_file_where_it_refuses_the_int_list(tmp_path):
    """The reason for write_scenario: rclpy refuses [50, 50, 50] for a double array."""
    import rclpy
    from conftest import DOMAIN_ID
    from rclpy.exceptions import InvalidParameterTypeException
    from rclpy.node import Node

    from ftc_ros.params import declare_table

    values = validate(ftc_controller={"kp": [50, 50, 50], "stale_ticks": 7})
    typed = P.write_scenario(values, tmp_path / "typed.yaml")
    untyped = tmp_path / "untyped.yaml"
    untyped.write_text("ftc_controller:\n  ros__parameters:\n    kp: [50, 50, 50]\n")

    def declared(path):
        ctx = rclpy.Context()
        rclpy.init(
            context=ctx, domain_id=DOMAIN_ID, args=["t", "--ros-args", "--params-file", str(path)]
        )
        try:
            node = Node("ftc_controller", context=ctx)
            try:
                return declare_table(node, law.NODE_PARAMETERS)
            finally:
                node.destroy_node()
        finally:
            ctx.try_shutdown()

    got = declared(typed)
    assert got["kp"] == [50.0, 50.0, 50.0] and got["stale_ticks"] == 7
    assert got == values["ftc_controller"]
    with pytest.raises(InvalidParameterTypeException):
        declared(untyped)


def test_the_runner_refuses_a_bad_set_before_it_starts_anything(tmp_path, capsys):
    from ftc_bringup import run_scenario

    args = run_scenario.parse_args(
        ["--set", "ftc_controller.kpp=1", "puma_sim.rate=fast", "--results", str(tmp_path)]
    )
    assert run_scenario.run(args) == 2
    err = capsys.readouterr().err
    assert "ftc_controller.kpp: unknown parameter of ftc_controller; did you mean kp?" in err
    assert "puma_sim.rate must be a number, got 'fast'" in err
    assert not any(tmp_path.iterdir())  # no run directory, no process log


def test_exponent_without_a_dot_is_a_number_on_the_command_line_and_in_files(tmp_path):
    from ftc_common.parameters import parse_value, read_yaml

    assert parse_value("1e-5") == 1e-5 and parse_value("-3E2") == -300.0
    assert parse_value("[1e-5, 2]") == [1e-5, 2] and parse_value("e5") == "e5"
    f = tmp_path / "s.yaml"
    f.write_text("puma_sim:\n  ros__parameters:\n    noise_std: 1e-5\n")
    assert read_yaml(f)["puma_sim"]["ros__parameters"]["noise_std"] == 1e-5


def test_the_one_set_parser_reads_yaml_values_and_checks_the_node():
    from ftc_analysis import paper
    from ftc_common.parameters import parse_sets

    nodes = ("puma_sim", "ftc_controller")
    got = parse_sets(["ftc_controller.kp=[50, 50, 50]", "puma_sim.noise_std=1e-5"], nodes)
    assert got == {"ftc_controller": {"kp": [50, 50, 50]}, "puma_sim": {"noise_std": 1e-5}}
    with pytest.raises(ValueError, match="takes NODE.NAME=VALUE, got 'puma_sim=1'"):
        parse_sets(["puma_sim=1"], nodes)
    with pytest.raises(ValueError, match="unknown node 'puma_simm'; did you mean puma_sim?"):
        parse_sets(["puma_simm.rate=1"], nodes)
    with pytest.raises(ValueError, match="is not a YAML value"):
        parse_sets(["puma_sim.rate=[1"], nodes)
    # the paper's command: the scenario's nodes, a bad item refused with its message (exit 2)
    with pytest.raises(paper.Refused, match="unknown node 'ftc_observer'"):
        paper.parse_sets(["ftc_observer.nn_k=[3,3,3]"])
