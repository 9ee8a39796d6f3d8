"""Production schedules: their changeovers and times with a plan's configurations, checked."""

import copy

import pytest

from fingerplan.check import check_plan
from fingerplan.cli import main
from fingerplan.model import InputError
from fingerplan.model.catalog import catalog_dir
from fingerplan.model.setup import SetupTimes
from fingerplan.schedule import plan_schedule, read_schedule

PAPER = (catalog_dir() / "wbk-paper.toml").read_text()


def _csv(tmp_path, text, name="schedule.csv"):
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "line", "key", "message"),
    [
        ("part,lot\na,10\nzz,5\n", 3, "part", "'zz' is not a part of the family"),
        ("part,lot\na,10\nb,-4\n", 3, "lot", "got '-4'"),
        ("# comment\npart,lot\n\na,ten\n", 4, "lot", "got 'ten'"),
        ("piece,amount\na,1\n", 1, "part", "header naming the columns"),
    ],
)
def test_a_bad_schedule_names_file_line_and_key(tmp_path, text, line, key, message):
    path = _csv(tmp_path, text)
    with pytest.raises(InputError) as error:
        read_schedule(path, ["a", "b"])
    said = str(error.value)
    assert f"{path}, line {line}" in said and f"key '{key}'" in said and message in said, said


def test_a_schedule_reads_in_order(tmp_path):
    path = _csv(tmp_path, "Part, Lot\n# first shift\nb,3\na,10\nb,2\n")
    schedule = read_schedule(path, ["a", "b"], ordered=False)
    assert schedule.rows == (("b", 3, 3), ("a", 10, 4), ("b", 2, 5)) and not schedule.ordered


def _bad_kit(tmp_path, edit):
    path = tmp_path / "kit.toml"
    path.write_text(edit(PAPER))
    return path


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (
            lambda t, parts: ["--schedule", str(_csv(t, "part,lot\nnot-a-part,3\n"))],
            ["schedule.csv, line 2", "key 'part'", "not a part of the family"],
        ),
        (
            lambda t, parts: ["--schedule", str(_csv(t, f"part,lot\n{parts[0].stem},-1\n"))],
            ["schedule.csv, line 2", "key 'lot'", "'-1'"],
        ),
        (
            lambda t, parts: [
                "--kit",
                str(_bad_kit(t, lambda s: s.replace('["R20B", "G4A"', '["R20B", "G9Z"'))),
            ],
            ["kit.toml, line", "key 'setup.operations.mount_module'", "'G9Z' is not in"],
        ),
        (
            lambda t, parts: [
                "--kit",
                str(
                    _bad_kit(
                        t, lambda s: s.replace("count = 2\n", 'count = 2\nprice = "9 EUR"\n', 1)
                    )
                ),
            ],
            ["kit.toml, line", "key 'modules.B_1.price'", "expected a number"],
        ),
        (
            lambda t, parts: [
                "--setup",
                str(_bad_kit(t, lambda s: s.replace("T90S = {", "T91S = {"))),
            ],
            ["kit.toml, line", "key 'setup.operations", "'T90S' is not in"],
        ),
    ],
)
def test_bad_shop_floor_input_is_one_line_and_exit_2(
    tmp_path, capsys, small_family, argv, expected
):
    code = main(["plan", *map(str, small_family[:2]), *argv(tmp_path, small_family)])
    out, err = capsys.readouterr()
    assert code == 2, (out, err)
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    for text in expected:
        assert text in err, err


@pytest.mark.slow
def test_schedule_changeovers_and_times_are_checked(two_plan, two_family, tmp_path):
    plan = two_plan
    names = [p.stem for p in two_family]
    by = {p.name: p for p in plan.parts}
    # Alternate between parts of the two configurations: a changeover at every row.
    first = plan.configurations[0].parts[0]
    second = plan.configurations[1].parts[0]
    rows = [first, second, first, second]
    text = "part,lot\n" + "".join(f"{p},{10 * (k + 1)}\n" for k, p in enumerate(rows))
    ordered = plan_schedule(plan, read_schedule(_csv(tmp_path, text), names))
    sch = ordered.schedule
    assert len(sch.changeovers) == 3 and sch.first == by[first].configuration
    times = SetupTimes(plan.kit, plan.kit.setup)
    seqs = {c.id: c.configuration.sequence for c in plan.configurations}
    expected = sum(
        times.changeover(seqs[c.source], seqs[c.target]).seconds for c in sch.changeovers
    )
    assert sch.setup_seconds == pytest.approx(expected)
    # Cycle time: the closing time over the jaw's travel from the pre-grasp opening.
    g = plan.gripper
    for row in sch.rows:
        grip = by[row.part].grip
        travel = grip.pre_grasp_jaw_x - grip.jaw_x
        assert row.cycle_seconds == pytest.approx(g.closing_time * travel / g.stroke)
    assert sch.gripping_seconds == pytest.approx(sum(r.lot * r.cycle_seconds for r in sch.rows))
    data = ordered.to_dict()
    assert data["schedule"]["order"] == "given"
    assert check_plan(data) == []
    # Unordered, the same lots need a single changeover.
    free = plan_schedule(plan, read_schedule(_csv(tmp_path, text), names, ordered=False))
    assert len(free.schedule.changeovers) == 1
    assert free.schedule.setup_seconds < sch.setup_seconds
    data_free = free.to_dict()
    assert data_free["schedule"]["order"] == "exact"
    assert check_plan(data_free) == []
    # What the check finds: a row moved, a time changed, a lot made negative.
    moved = copy.deepcopy(data)
    moved["schedule"]["rows"].reverse()
    assert check_plan(moved)
    slower = copy.deepcopy(data)
    slower["schedule"]["changeovers"][0]["time"] += 5.0
    assert any("changeover" in p for p in check_plan(slower))
    negative = copy.deepcopy(data)
    negative["schedule"]["rows"][0]["lot"] = -3
    assert any("lot" in p for p in check_plan(negative))
