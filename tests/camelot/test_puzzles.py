"""The path-building puzzles (docs/camelot.md, "The puzzles"): walking rules, the file format and
its one-line refusals, the solver (cross-checked by a naive search that shares none of its
shortcuts), the library's unique solutions, the live board, the placement -> good / bad / wait
map, and ``hrclab camelot puzzles``."""

from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from hrclab.cli import app
from hrclab.scenarios.camelot import puzzle as pzm
from hrclab.scenarios.camelot.puzzle import (
    Board,
    Placement,
    _Masks,
    action_of,
    check,
    find_path,
    get_puzzle,
    judge,
    library,
    load_puzzle,
    parse_puzzle,
    solve,
)

ROOT = Path(__file__).resolve().parents[2]
runner = CliRunner()

# the module docstring's puzzle: the tall stairs at (2, 0) and the low stairs at (1, 0)
DEMO = {
    "id": "demo",
    "title": "Two stairs",
    "practice": True,
    "board": [".#..#", "....P", "K..##", "#..##"],
    "cubes": [{"id": "tall", "shape": ["/", "#"]}, {"id": "low", "shape": ["/"]}],
}


# two interchangeable cubes fill the gap: {a: (1, 0), b: (2, 0)} and {a: (2, 0), b: (1, 0)}
TWINS = ["....", "K..P", "#..#"]


def _with(**kw) -> dict:
    return {**DEMO, **kw}


def _refusal(data) -> str:
    with pytest.raises(ValueError) as exc:
        parse_puzzle(data)
    msg = str(exc.value)
    assert "\n" not in msg
    return msg


# --------------------------------------------------------------------------------------------
# an independent solver: every combination of in-board positions, support by fixed point, BFS
# --------------------------------------------------------------------------------------------


def _naive_solutions(pz) -> list[dict]:
    cubes = pz.cubes
    reserved = {pz.knight, pz.princess}
    options = []
    for c in cubes:
        opts = []
        for y in range(pz.height):
            for x in range(pz.width):
                cells = c.at((x, y))
                if all(
                    0 <= a < pz.width
                    and 0 <= b < pz.height
                    and (a, b) not in pz.fixed
                    and (a, b) not in reserved
                    for a, b in cells
                ):
                    opts.append(((x, y), cells))
        options.append(opts)
    found = []

    def all_supported(chosen) -> bool:
        held: set[int] = set()
        changed = True
        while changed:
            changed = False
            solid = set(pz.fixed)
            for i in held:
                solid |= set(chosen[i][1])
            for i, (_, cells) in enumerate(chosen):
                if i in held:
                    continue
                if any(b == 0 or ((a, b - 1) in solid and (a, b - 1) not in cells) for a, b in cells):
                    held.add(i)
                    changed = True
        return len(held) == len(chosen)

    def rec(i, chosen, used):
        if i == len(cubes):
            if all_supported(chosen):
                solid = dict(pz.fixed)
                for _, cells in chosen:
                    solid.update(cells)
                if find_path(pz, solid) is not None:
                    found.append({c.id: chosen[k][0] for k, c in enumerate(cubes)})
            return
        for pos, cells in options[i]:
            if used.isdisjoint(cells):
                rec(i + 1, [*chosen, (pos, cells)], used | set(cells))

    rec(0, [], set())
    return found


def _random_puzzle(rng: np.random.Generator, n_cubes: int) -> dict:
    shapes = [["#"], ["/"], ["\\"], ["##"], ["/#"], ["#", "#"], ["\\", "#"], [".#", "##"]]
    w, h = int(rng.integers(4, 6)), int(rng.integers(3, 5))
    grid = [["."] * w for _ in range(h)]  # grid[y][x], y up
    for x in range(w):
        for y in range(int(rng.integers(0, h - 1))):
            grid[y][x] = "#/\\"[int(rng.integers(0, 3))] if rng.random() < 0.3 else "#"
    for fig, x in (("K", 0), ("P", w - 1)):
        y = int(rng.integers(1, h))
        grid[y][x] = fig
    picks = rng.choice(len(shapes), size=n_cubes, replace=True)
    return {
        "id": "r",
        "title": "random",
        "practice": False,
        "board": ["".join(grid[y]) for y in reversed(range(h))],
        "cubes": [{"id": f"c{i}", "shape": shapes[k]} for i, k in enumerate(picks)],
    }


def _unsolved(data: dict):
    """The puzzle of ``data`` without the uniqueness check (to count its solutions)."""
    orig = pzm.solve
    try:
        pzm.solve = lambda pz, limit=2: [{}]  # type: ignore[assignment]
        return pzm.parse_puzzle(data)
    finally:
        pzm.solve = orig


def test_the_solver_finds_every_solution_the_naive_search_finds():
    """On 300 random small boards the solver's set of solutions is the naive search's."""
    rng = np.random.default_rng(20210917)
    seen = {0: 0, 1: 0, "many": 0}
    for k in range(300):
        data = _random_puzzle(rng, 2 + k % 2)
        pz = _unsolved(data)
        fast = solve(pz, limit=10_000)
        slow = _naive_solutions(pz)
        assert sorted(map(sorted, (s.items() for s in fast))) == sorted(
            map(sorted, (s.items() for s in slow))
        ), data
        seen[len(slow) if len(slow) < 2 else "many"] += 1
    assert all(v >= 10 for v in seen.values()), seen  # the sample exercises all three outcomes


def _terrain(rng: np.random.Generator) -> dict:
    """A board of columns of random heights, stairs on some tops, the figures on the end columns."""
    w, h = int(rng.integers(3, 9)), int(rng.integers(3, 7))
    grid = [["."] * w for _ in range(h)]
    for x in range(w):
        top = int(rng.integers(1, h))
        for y in range(top):
            grid[y][x] = "#"
        if rng.random() < 0.4:
            grid[top - 1][x] = "/\\"[int(rng.integers(0, 2))]
        if x in (0, w - 1) and top < h:
            grid[top][x] = "K" if x == 0 else "P"
    if not any("K" in r for r in grid) or not any("P" in r for r in grid):
        return _terrain(rng)
    return _with(board=["".join(grid[y]) for y in reversed(range(h))])


def test_the_flood_fill_agrees_with_the_path_search():
    rng = np.random.default_rng(7)
    agree = {True: 0, False: 0}
    for _ in range(600):
        pz = _unsolved(_terrain(rng))
        m = _Masks(pz)
        solid = dict(pz.fixed)
        up = m.of(c for c, k in solid.items() if k == "/")
        down = m.of(c for c, k in solid.items() if k == "\\")
        joined = m.joined(m.of(solid), up, down)
        path = find_path(pz, solid)
        assert joined == (path is not None), pz.to_file()["board"]
        agree[joined] += 1
    assert min(agree.values()) >= 30, agree


# --------------------------------------------------------------------------------------------
# the walking rules
# --------------------------------------------------------------------------------------------


def _path(board: list[str]):
    data = _with(board=board)
    pz = _unsolved(data)
    return find_path(pz, dict(pz.fixed))


def test_walking_on_one_level():
    assert _path(["...", "K.P", "###"]) == [(0, 1), (1, 1), (2, 1)]


def test_no_step_up_or_down_without_stairs():
    assert _path(["..P", "K.#", "###"]) is None
    assert _path(["K..", "#.P", "###"]) is None


def test_stairs_rising_right_climb_and_descend():
    assert _path(["..P", "K/#", "###"]) == [(0, 1), (1, 2), (2, 2)]
    assert _path(["K..", "#/P", "###"]) is None  # a / rises to the right: not down to the right
    assert _path(["P..", "#/K", "###"]) is None  # its high side is a wall from the right
    assert _path(["...", ".K.", "P/.", "###"]) == [(1, 2), (0, 1)]  # down it to the left


def test_stairs_rising_left():
    assert _path(["K..", "#\\P", "###"]) == [(0, 2), (1, 2), (2, 1)]
    assert _path(["..P", "K\\#", "###"]) is None


def test_the_table_is_water_and_a_gap_is_a_gap():
    assert _path(["...", "K.P", "#.#"]) is None  # (1, 1) has nothing under it
    assert _path(["...", "...", "K.P"]) is None  # figures on row 0 stand on the table


def test_a_path_passes_under_a_roof():
    assert _path(["###", "K.P", "###"]) == [(0, 1), (1, 1), (2, 1)]


# --------------------------------------------------------------------------------------------
# the library
# --------------------------------------------------------------------------------------------


def test_the_library_has_two_practice_puzzles_and_five_study_puzzles():
    lib = library()
    practice = [p for p in lib.values() if p.practice]
    study = [p for p in lib.values() if not p.practice]
    assert len(lib) >= 7 and len(practice) == 2 and len(study) == 5
    assert all(len(p.cubes) == 2 for p in practice)
    assert all(2 <= len(p.cubes) <= 5 for p in study)
    assert {len(p.cubes) for p in study} >= {3, 4, 5}
    assert list(lib)[:2] == [p.id for p in practice]  # practice first


@pytest.mark.parametrize("pid", sorted(library()))
def test_each_library_puzzle_has_exactly_one_solution(pid):
    pz = library()[pid]
    assert solve(pz, limit=10) == [dict(pz.solution)]
    assert _naive_solutions(pz) == [dict(pz.solution)]


@pytest.mark.parametrize("pid", sorted(library()))
def test_every_cube_of_a_library_puzzle_is_on_the_path_or_holds_it_up(pid):
    """Our design rule (docs/camelot.md): no cube is uniquely placed only because it has one
    harmless place to park; taking any cube away breaks the path."""
    pz = library()[pid]
    for c in pz.cubes:
        solid = dict(pz.fixed)
        for o in pz.cubes:
            if o.id != c.id:
                solid.update(o.at(pz.solution[o.id]))
        assert find_path(pz, solid) is None, c.id


@pytest.mark.parametrize("pid", sorted(library()))
def test_the_library_files_round_trip(pid):
    path = ROOT / "src/hrclab/scenarios/camelot/puzzles" / f"{pid}.json"
    assert json.loads(path.read_text()) == library()[pid].to_file()
    assert load_puzzle(path) == library()[pid]


def test_the_puzzle_files_are_package_data():
    conf = tomllib.loads((ROOT / "pyproject.toml").read_text())
    assert "puzzles/*.json" in conf["tool"]["setuptools"]["package-data"]["hrclab.scenarios.camelot"]


def test_get_puzzle_names_the_library_on_an_unknown_id():
    assert get_puzzle("puzzle-1").id == "puzzle-1"
    with pytest.raises(ValueError, match=r"puzzle = 'nope': not in the library; allowed: practice-1, "):
        get_puzzle("nope")


# --------------------------------------------------------------------------------------------
# refusals: one line naming the field and the allowed range
# --------------------------------------------------------------------------------------------


def test_two_solutions_are_refused_naming_both():
    # two identical cubes: swapping them is a second solution
    msg = _refusal(_with(board=TWINS, cubes=[{"id": "a", "shape": ["/"]}, {"id": "b", "shape": ["/"]}]))
    assert msg == (
        "puzzle: two solutions: a at (1, 0), b at (2, 0); and a at (2, 0), b at (1, 0); "
        "a puzzle needs exactly one"
    )
    # a board already joined: the cubes have two harmless places to park
    cubes = [{"id": "a", "shape": ["#"]}, {"id": "b", "shape": ["/"]}]
    msg = _refusal(_with(board=["......", "#....#", "K....P", "######"], cubes=cubes))
    assert msg.startswith("puzzle: two solutions: a at (0, 3), b at (5, 3); and ")


def test_no_solution_is_refused():
    msg = _refusal(_with(board=[".....", "K...P", "#...#", "#...#"]))
    assert msg == (
        "puzzle: no solution: no placement of the 2 cubes builds a path from the knight to the "
        "princess; a puzzle needs exactly one"
    )


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        ({"id": "Has Space"}, "puzzle: id = 'Has Space': must be 1-32 characters"),
        ({"title": ""}, "puzzle: title = '': String should have at least 1 character"),
        ({"title": "x" * 81}, "puzzle: title = 'xxxxxxxx"),
        ({"practice": "yes"}, "puzzle: practice = 'yes': Input should be a valid boolean"),
        ({"board": "K..P"}, "puzzle: board = 'K..P': Input should be a valid list"),
        ({"board": ["K.P", "###"]}, "2 rows; allowed: 3 to 6 rows"),
        ({"board": ["...", "K.P", "###"] * 3}, "9 rows; allowed: 3 to 6 rows"),
        ({"board": ["..", "KP", "##"]}, "2 columns; allowed: 3 to 8 columns"),
        ({"board": ["." * 9, "K" + "." * 7 + "P", "#" * 9]}, "9 columns; allowed: 3 to 8 columns"),
        ({"board": ["...", "K.P", "####"]}, "rows of 3 and 4 cells; every row must be as wide"),
        ({"board": ["...", "K.P", "#x#"]}, "character 'x'; allowed: '.', '#', '/', '\\', 'K', 'P'"),
        ({"board": ["...", "K.K", "###"]}, "2 'K' cells; the board needs exactly one knight ('K')"),
        ({"board": ["...", "K..", "###"]}, "0 'P' cells; the board needs exactly one princess ('P')"),
        ({"cubes": [{"id": "a", "shape": ["#"]}]}, "puzzle: cubes: 1 cubes; allowed: 2 to 5 cubes"),
        ({"cubes": [{"id": f"c{i}", "shape": ["#"]} for i in range(6)]}, "6 cubes; allowed: 2 to 5 cubes"),
        ({"cubes": [{"id": "a", "shape": ["#"]}] * 2}, "cubes: the id 'a' is used twice"),
        ({"cubes": [{"id": "A", "shape": ["#"]}, {"id": "b", "shape": ["#"]}]}, "cube id = 'A': must be"),
        ({"cubes": [{"id": "a", "shape": ["#"] * 4}, DEMO["cubes"][1]]}, "4 rows; allowed: 1 to 3 rows"),
        ({"cubes": [{"id": "a", "shape": ["####"]}, DEMO["cubes"][1]]}, "4 columns; allowed: 1 to 3 columns"),
        ({"cubes": [{"id": "a", "shape": ["#", "##"]}, DEMO["cubes"][1]]}, "rows of different lengths"),
        ({"cubes": [{"id": "a", "shape": ["K"]}, DEMO["cubes"][1]]}, "character 'K'; allowed: '#', '/'"),
        ({"cubes": [{"id": "a", "shape": ["#", "."]}, DEMO["cubes"][1]]}, "the bottom row is empty"),
        (
            {"cubes": [{"id": "a", "shape": ["##", "#."]}, DEMO["cubes"][1]]},
            "cube 'a': shape = ['##', '#.']: column 1 does not stand on the bottom row",
        ),
        ({"cubes": [{"id": "a", "shape": ["#"], "colour": "red"}, DEMO["cubes"][1]]}, "unknown field"),
        ({"cubes": [{"id": "a"}, DEMO["cubes"][1]]}, "puzzle: cubes.0.shape: missing"),
        ({"extra": 1}, "puzzle: extra: unknown field; allowed: id, title, practice, board, cubes"),
    ],
)
def test_each_bad_field_is_one_line_naming_it(change, expected):
    msg = _refusal(_with(**change))
    assert expected in msg, msg
    assert len(msg) < 220, msg


def test_a_missing_field_and_a_non_object_are_one_line():
    data = dict(DEMO)
    del data["practice"]
    assert (
        _refusal(data)
        == "puzzle: practice: missing; every field of a puzzle file is required (docs/camelot.md)"
    )
    assert _refusal([DEMO]) == "puzzle: a puzzle file holds one JSON object, not list"


def test_the_solver_budget_is_one_line(monkeypatch):
    monkeypatch.setattr(pzm, "MAX_NODES", 3)
    msg = _refusal(library()["puzzle-5"].to_file())
    assert msg == (
        "puzzle 'puzzle-5': the solver gave up after 3 placements; fill more of the board with fixed pieces"
    )


# --------------------------------------------------------------------------------------------
# judging a placement, the live board, the task model's actions
# --------------------------------------------------------------------------------------------


def test_check_compares_with_the_unique_solution():
    pz = parse_puzzle(DEMO)
    assert check(pz, "tall", (2, 0)) and check(pz, "low", (1, 0))
    assert not check(pz, "tall", (1, 0)) and not check(pz, "low", (2, 0))
    with pytest.raises(
        ValueError, match=r"cube = 'nope': puzzle 'demo' has no such cube; allowed: tall, low"
    ):
        check(pz, "nope", (0, 0))


def test_a_placement_maps_to_good_bad_and_a_skip_to_wait():
    pz = parse_puzzle(DEMO)
    good, bad, skip = judge(pz, "tall", (2, 0)), judge(pz, "tall", (1, 0)), Placement.skip()
    assert (good.action, bad.action, skip.action, action_of(None)) == ("good", "bad", "wait", "wait")
    assert good.to_dict() == {"action": "good", "cube": "tall", "x": 2, "y": 0, "correct": True}
    assert bad.to_dict() == {"action": "bad", "cube": "tall", "x": 1, "y": 0, "correct": False}
    assert skip.to_dict() == {"action": "wait", "cube": None, "x": None, "y": None, "correct": None}


def _wrong_fit(board: Board, cube: str):
    """The first position (bottom row first) where ``cube`` fits now but is wrong."""
    pz = board.puzzle
    return next(
        (x, y)
        for y in range(pz.height)
        for x in range(pz.width)
        if (x, y) != pz.solution[cube] and board.fits(cube, (x, y)) is None
    )


def test_the_board_counts_placed_and_wrong_cubes():
    pz = library()["puzzle-3"]
    b = Board(pz)
    sol = pz.solution
    assert b.state == (0, 0) and b.reserve == [c.id for c in pz.cubes]
    assert b.place("pillar", sol["pillar"]).action == "good"
    wrong = b.place("stairs-right", (6, 1))
    assert wrong.action == "bad" and b.state == (1, 1)
    assert b.skip().action == "wait" and b.state == (1, 1)
    # a second wrong cube is a second wrong cube
    assert b.place("staircase-left", _wrong_fit(b, "staircase-left")).action == "bad"
    assert b.state == (1, 2) and not b.solved
    assert [h["cube"] for h in b.history] == ["pillar", "stairs-right", None, "staircase-left"]
    assert [h["action"] for h in b.history] == ["good", "bad", "wait", "bad"]
    # the robot's "correct" removes the last wrong cube first, its "good" places the next one
    while b.wrong:
        b.remove(b.to_remove(), by="robot")
    assert b.state == (1, 0)
    while (nxt := b.next_cube()) is not None:
        assert b.place(*nxt, by="robot").action == "good"
    assert b.solved and b.state == (4, 0) and b.path() is not None
    assert b.path()[0] == pz.knight and b.path()[-1] == pz.princess


def test_with_no_wrong_cube_correct_removes_a_placed_one():
    pz = parse_puzzle(DEMO)
    b = Board(pz)
    b.place("tall", (2, 0))
    assert b.to_remove() == "tall"
    assert Board(pz).to_remove() is None


def test_a_placement_that_does_not_fit_is_refused_and_changes_nothing():
    pz = parse_puzzle(DEMO)
    b = Board(pz)
    cases = {
        (5, 0): "leaves the board (5 x 4 cells)",
        (3, 0): "overlaps the piece at (3, 1)",
        (4, 1): "covers the princess",
        (2, 2): "would float: nothing under it",
    }
    for pos, why in cases.items():
        with pytest.raises(ValueError) as exc:
            b.place("tall", pos)
        assert str(exc.value) == f"cube 'tall' at {pos} {why}"
    with pytest.raises(ValueError, match="covers the knight"):
        b.place("low", (0, 1))
    assert b.state == (0, 0) and b.history == []
    b.place("low", (1, 0))
    with pytest.raises(ValueError, match=r"cube 'low' is already on the board at \(1, 0\)"):
        b.place("low", (3, 0))


def test_a_cube_holding_another_up_cannot_be_removed_first():
    pz = parse_puzzle(DEMO)
    b = Board(pz)
    b.place("low", (1, 0))
    b.place("tall", (1, 1))  # wrong: resting on the low stairs
    with pytest.raises(ValueError, match="cube 'low' holds up cube 'tall': remove that one first"):
        b.remove("low")
    assert b.to_remove() == "tall"
    with pytest.raises(ValueError, match="cube 'tall' is not on the board"):
        Board(pz).remove("tall")


# --------------------------------------------------------------------------------------------
# hrclab camelot puzzles
# --------------------------------------------------------------------------------------------


def _run(*args):
    return runner.invoke(app, ["camelot", "puzzles", *map(str, args)])


def _one_error(res) -> str:
    assert res.exit_code == 2, res.output
    lines = res.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), res.stderr
    return lines[0]


def test_cli_lists_the_library_as_json():
    res = _run("--json")
    assert res.exit_code == 0, res.output
    data = json.loads(res.stdout)
    assert data == [{"id": p.id, "cubes": len(p.cubes), "practice": p.practice} for p in library().values()]
    assert all(list(d) == ["id", "cubes", "practice"] for d in data)
    assert all(isinstance(d["cubes"], int) and isinstance(d["practice"], bool) for d in data)


def test_cli_lists_the_library_as_a_table():
    res = _run()
    assert res.exit_code == 0, res.output
    for pz in library().values():
        assert pz.id in res.stdout and pz.title in res.stdout


def test_cli_check_ok(tmp_path):
    f = tmp_path / "mine.json"
    f.write_text(json.dumps(DEMO))
    res = _run("--check", f)
    assert res.exit_code == 0, res.output
    assert res.stdout.strip().splitlines() == [
        "ok: practice puzzle 'demo' (2 cubes, 5 x 4 board) has exactly one solution: "
        "tall at (2, 0), low at (1, 0)"
    ]
    res = _run("--check", f, "--json")
    assert res.exit_code == 0 and json.loads(res.stdout) == [{"id": "demo", "cubes": 2, "practice": True}]


def test_cli_check_refuses_two_solutions_in_one_line(tmp_path):
    f = tmp_path / "twice.json"
    f.write_text(
        json.dumps(_with(board=TWINS, cubes=[{"id": "a", "shape": ["/"]}, {"id": "b", "shape": ["/"]}]))
    )
    line = _one_error(_run("--check", f))
    assert line.startswith(f"error: --check = '{f}': two solutions: ")


@pytest.mark.parametrize(
    ("content", "expected"),
    [
        (None, "no such file"),
        ("dir", "a folder with no *.json puzzle file"),
        (b"", "not JSON (Expecting value at line 1, column 1)"),
        (b"{ not json", "not JSON (Expecting property name enclosed in double quotes at line 1, column 3)"),
        (b"\xff\xfe{}", "not a UTF-8 text file"),
        (b" " * (64 * 1024 + 1), "65,537 bytes; a puzzle file is at most 64 KiB"),
        (b"[" * 10_000 + b"]" * 10_000, "not a puzzle file (JSON nested too deeply)"),
        (b"[1, 2]", "a puzzle file holds one JSON object, not list"),
        (json.dumps({**DEMO, "board": ["K..P"]}).encode(), "board = ['K..P']: 1 rows; allowed: 3 to 6 rows"),
    ],
)
def test_cli_check_bad_files_are_one_line(tmp_path, content, expected):
    f = tmp_path / "p.json"
    if content == "dir":
        f.mkdir()
    elif content is not None:
        f.write_bytes(content)
    line = _one_error(_run("--check", f))
    assert line.startswith(f"error: --check = '{f}': ") and expected in line, line


def test_the_docs_example_is_the_shipped_practice_puzzle():
    text = (ROOT / "docs/camelot.md").read_text(encoding="utf-8")
    section = text[text.index("### Puzzle files") :]
    example = section[
        section.index("```json") + len("```json") : section.index("```", section.index("```json") + 7)
    ]
    assert json.loads(example) == library()["practice-1"].to_file()


def test_check_a_folder_checks_every_file_and_refuses_a_repeated_id(tmp_path):
    shipped = Path(pzm.__file__).parent / "puzzles"
    res = runner.invoke(app, ["camelot", "puzzles", "--check", str(shipped)])
    assert res.exit_code == 0, res.output
    assert res.output.count("has exactly one solution") == len(pzm.library()) == 7
    for f in sorted(shipped.glob("*.json"))[:2]:
        (tmp_path / f.name).write_text(f.read_text())
    (tmp_path / "copy.json").write_text(sorted(shipped.glob("*.json"))[0].read_text())
    res = runner.invoke(app, ["camelot", "puzzles", "--check", str(tmp_path)])
    assert res.exit_code == 2 and "is also the id of" in res.output, res.output
    assert len(res.output.strip().splitlines()) == 1
    empty = tmp_path / "empty"
    empty.mkdir()
    res = runner.invoke(app, ["camelot", "puzzles", "--check", str(empty)])
    assert res.exit_code == 2 and "no *.json puzzle file" in res.output, res.output
