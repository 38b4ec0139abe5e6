"""A path-building cube puzzle in the spirit of Camelot Jr. (CM §4, CM §5.1, CM §5.3.1).

"All the cubes must be positioned correctly to build a path between the two figures" (CM §5.1):
this module is that puzzle as data -- the board, the walking rules, the puzzle file format, a
solver that proves a puzzle has exactly one solution, the live board a participant plays on,
and the map from a placement to the task model's actions (CM Table 2). The rules, the file
format and every choice are in ``docs/camelot.md`` ("The puzzles").

**The board** is a grid seen *from the side*: ``width`` columns (x = 0 at the left) and
``height`` rows (y = 0 at the bottom). A cell is empty, a block ``#``, or stairs: ``/`` rises to
the right, ``\\`` rises to the left. Blocks and stairs are solid. Below row 0 is the table, which
holds pieces up but is water for the figures: nobody stands on it. The knight ``K`` and the
princess ``P`` each stand in one empty cell.

**Cubes** are the pieces the participant places, each with its own shape (a few cells of
``#``, ``/``, ``\\``), never rotated. Every column of a shape is filled from the shape's bottom row
up, so a cube rests on whatever is under its bottom row. A cube's *position* is the board cell
of its bottom-left cell, ``(x, y)``. A cube *fits* at a position when all its cells are inside
the board, on empty cells that are not a figure's, and it is *supported*: one of its bottom
cells is on row 0 (the table) or just above a solid cell.

**Walking** (the knight's path): a *spot* is an empty cell just above a solid cell (a figure's
cell counts as empty). From a spot a figure may

* walk one cell left or right to a spot on the same row;
* climb stairs: from ``(x, y)`` onto ``(x + 1, y + 1)`` when ``(x + 1, y)`` is ``/``, or onto
  ``(x - 1, y + 1)`` when ``(x - 1, y)`` is ``\\`` (the target being a spot), and go back down
  the same way.

Nothing else: no step up or down without stairs, no jumps, no falls, no ladders. A *path* joins
the knight's cell to the princess's cell by such moves.

**A puzzle** is correct when exactly one placement of *all* its cubes (each fitting, none
overlapping) builds a path: :func:`solve` searches every placement and :func:`load_puzzle`
refuses a puzzle with two solutions or none. A participant's placement is judged by the puzzle,
never by the participant: :func:`check` compares it with the unique solution.

>>> pz = parse_puzzle({
...     "id": "demo", "title": "Two stairs", "practice": True,
...     "board": [".#..#",
...               "....P",
...               "K..##",
...               "#..##"],
...     "cubes": [{"id": "tall", "shape": ["/", "#"]}, {"id": "low", "shape": ["/"]}],
... })
>>> pz.solution
{'tall': (2, 0), 'low': (1, 0)}
>>> check(pz, "low", (1, 0)), check(pz, "low", (3, 2))
(True, False)
>>> board = Board(pz)
>>> board.place("low", (3, 2)).to_dict()
{'action': 'bad', 'cube': 'low', 'x': 3, 'y': 2, 'correct': False}
>>> board.state, board.to_remove()
((0, 1), 'low')
>>> board.remove("low"); board.place("tall", (2, 0)).action, board.next_cube()
('good', ('low', (1, 0)))
>>> board.place("low", (1, 0)).action, board.solved, board.path()
('good', True, [(0, 1), (1, 1), (2, 2), (3, 2), (4, 2)])
"""

from __future__ import annotations

import json
import re
from collections import deque
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field, replace
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

__all__ = [
    "MAX_CUBES",
    "MAX_FILE_BYTES",
    "MAX_HEIGHT",
    "MAX_WIDTH",
    "MIN_CUBES",
    "MIN_HEIGHT",
    "MIN_WIDTH",
    "Board",
    "Cube",
    "CubeSpec",
    "Placement",
    "Puzzle",
    "PuzzleFile",
    "action_of",
    "check",
    "find_path",
    "get_puzzle",
    "judge",
    "library",
    "library_entries",
    "load_puzzle",
    "load_puzzles",
    "parse_puzzle",
    "read_puzzle_text",
    "solve",
]

MIN_WIDTH, MAX_WIDTH = 3, 8
MIN_HEIGHT, MAX_HEIGHT = 3, 6
MIN_CUBES, MAX_CUBES = 2, 5
#: a cube's shape is at most this many columns wide and rows tall
MAX_SHAPE = 3
#: a puzzle file larger than this is refused before it is read (the largest board is ~1 KiB)
MAX_FILE_BYTES = 64 * 1024
#: the solver's budget of partial placements tried; every board the format allows stays far below
#: it (``docs/camelot.md``), it is a guard against a future change that would make a search explode
MAX_NODES = 2_000_000

SOLID = frozenset("#/\\")
_BOARD_CHARS = frozenset(".#/\\KP")
_SHAPE_CHARS = frozenset(".#/\\")
_ID = re.compile(r"[a-z0-9][a-z0-9_-]{0,31}")
_ID_RULE = "1-32 characters: lowercase letters, digits, '-' or '_', starting with a letter or digit"

Cell = tuple[int, int]


def _short(v: object, n: int = 40) -> str:
    text = repr(v)
    return text if len(text) <= n else text[: n - 3] + "..."


# --------------------------------------------------------------------------------------------
# The file format (docs/camelot.md, "Puzzle files")
# --------------------------------------------------------------------------------------------


class CubeSpec(BaseModel):
    """One cube of a puzzle file: its ``id`` and its ``shape`` (rows, top row first)."""

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    id: str = Field(description=_ID_RULE)
    shape: list[str] = Field(description="rows of '#', '/', '\\', '.', top row first; at most 3 x 3")

    @field_validator("id")
    @classmethod
    def _id(cls, v: str) -> str:
        if not _ID.fullmatch(v):
            raise ValueError(f"cube id = {_short(v)}: must be {_ID_RULE}")
        return v

    @model_validator(mode="after")
    def _shape(self) -> CubeSpec:
        rows, where = self.shape, f"cube {self.id!r}: shape = {_short(self.shape)}"
        if not 1 <= len(rows) <= MAX_SHAPE:
            raise ValueError(f"{where}: {len(rows)} rows; allowed: 1 to {MAX_SHAPE} rows")
        widths = {len(r) for r in rows}
        if len(widths) != 1:
            raise ValueError(f"{where}: rows of different lengths; every row must be as wide")
        width = widths.pop()
        if not 1 <= width <= MAX_SHAPE:
            raise ValueError(f"{where}: {width} columns; allowed: 1 to {MAX_SHAPE} columns")
        bad = sorted({c for r in rows for c in r} - _SHAPE_CHARS)
        if bad:
            raise ValueError(f"{where}: character {bad[0]!r}; allowed: '#', '/', '\\', '.'")
        if not any(c != "." for c in rows[-1]):
            raise ValueError(f"{where}: the bottom row is empty; draw the shape from its bottom row")
        for x in range(width):
            column = [r[x] for r in reversed(rows)]  # bottom up
            height = len(column) - next((i for i, c in enumerate(reversed(column)) if c != "."), len(column))
            if height == 0 or any(c == "." for c in column[:height]):
                raise ValueError(
                    f"{where}: column {x} does not stand on the bottom row; every column must be "
                    "filled from the bottom row up (no holes, no overhangs)"
                )
        return self


class PuzzleFile(BaseModel):
    """A puzzle file (``docs/camelot.md``, "Puzzle files"): strict JSON, every field required.

    The board's rows are drawn top row first: ``.`` empty, ``#`` block, ``/`` and ``\\`` stairs,
    ``K`` the knight, ``P`` the princess (exactly one of each).
    """

    model_config = ConfigDict(strict=True, extra="forbid", frozen=True)

    id: str = Field(description=_ID_RULE)
    title: str = Field(min_length=1, max_length=80, description="shown to the participant")
    practice: bool = Field(description="a practice puzzle (CM §5.3.1: two before the study's)")
    board: list[str] = Field(description="rows, top row first")
    cubes: list[CubeSpec] = Field(description=f"{MIN_CUBES} to {MAX_CUBES} cubes")

    @field_validator("id")
    @classmethod
    def _id(cls, v: str) -> str:
        if not _ID.fullmatch(v):
            raise ValueError(f"id = {_short(v)}: must be {_ID_RULE}")
        return v

    @field_validator("board")
    @classmethod
    def _board(cls, rows: list[str]) -> list[str]:
        where = f"board = {_short(rows)}"
        if not MIN_HEIGHT <= len(rows) <= MAX_HEIGHT:
            raise ValueError(f"{where}: {len(rows)} rows; allowed: {MIN_HEIGHT} to {MAX_HEIGHT} rows")
        widths = sorted({len(r) for r in rows})
        if len(widths) != 1:
            raise ValueError(
                f"{where}: rows of {widths[0]} and {widths[-1]} cells; every row must be as wide"
            )
        if not MIN_WIDTH <= widths[0] <= MAX_WIDTH:
            raise ValueError(f"{where}: {widths[0]} columns; allowed: {MIN_WIDTH} to {MAX_WIDTH} columns")
        bad = sorted({c for r in rows for c in r} - _BOARD_CHARS)
        if bad:
            raise ValueError(f"{where}: character {bad[0]!r}; allowed: '.', '#', '/', '\\', 'K', 'P'")
        for fig, name in (("K", "knight"), ("P", "princess")):
            n = sum(r.count(fig) for r in rows)
            if n != 1:
                raise ValueError(f"{where}: {n} {fig!r} cells; the board needs exactly one {name} ({fig!r})")
        return rows

    @field_validator("cubes")
    @classmethod
    def _cubes(cls, cubes: list[CubeSpec]) -> list[CubeSpec]:
        if not MIN_CUBES <= len(cubes) <= MAX_CUBES:
            raise ValueError(f"cubes: {len(cubes)} cubes; allowed: {MIN_CUBES} to {MAX_CUBES} cubes")
        ids = [c.id for c in cubes]
        dup = next((i for n, i in enumerate(ids) if i in ids[:n]), None)
        if dup is not None:
            raise ValueError(f"cubes: the id {dup!r} is used twice; give each cube its own id")
        return cubes


# --------------------------------------------------------------------------------------------
# The puzzle and its solver
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Cube:
    """A cube: its id and its cells ``(dx, dy, kind)`` from its bottom-left cell (dy up)."""

    id: str
    cells: tuple[tuple[int, int, str], ...]

    @property
    def width(self) -> int:
        return 1 + max(dx for dx, _, _ in self.cells)

    @property
    def height(self) -> int:
        return 1 + max(dy for _, dy, _ in self.cells)

    @property
    def shape(self) -> list[str]:
        """The shape's rows, top row first, as in the file."""
        rows = [["."] * self.width for _ in range(self.height)]
        for dx, dy, kind in self.cells:
            rows[self.height - 1 - dy][dx] = kind
        return ["".join(r) for r in rows]

    def at(self, pos: Cell) -> dict[Cell, str]:
        """The board cells the cube covers at ``pos`` and their kinds."""
        x, y = pos
        return {(x + dx, y + dy): kind for dx, dy, kind in self.cells}


@dataclass(frozen=True)
class Puzzle:
    """A validated puzzle with its unique ``solution`` (cube id -> position), from
    :func:`parse_puzzle` / :func:`load_puzzle` / :func:`get_puzzle`."""

    id: str
    title: str
    practice: bool
    width: int
    height: int
    fixed: Mapping[Cell, str]
    knight: Cell
    princess: Cell
    cubes: tuple[Cube, ...]
    solution: Mapping[str, Cell] = field(default_factory=dict)

    def cube(self, cube_id: str) -> Cube:
        """The cube ``cube_id`` (a one-line error naming the puzzle's cubes otherwise)."""
        for c in self.cubes:
            if c.id == cube_id:
                return c
        ids = ", ".join(c.id for c in self.cubes)
        raise ValueError(f"cube = {_short(cube_id)}: puzzle {self.id!r} has no such cube; allowed: {ids}")

    def fits(self, cube_id: str, pos: Cell, solid: Mapping[Cell, str] | None = None) -> str | None:
        """Why ``cube_id`` cannot go at ``pos`` on a board whose solid cells are ``solid`` (default:
        the fixed pieces alone), or None when it fits (inside, on empty cells, supported)."""
        solid = self.fixed if solid is None else solid
        cells = self.cube(cube_id).at(pos)
        for x, y in cells:
            if not (0 <= x < self.width and 0 <= y < self.height):
                return f"cube {cube_id!r} at {pos} leaves the board ({self.width} x {self.height} cells)"
            if (x, y) in solid:
                return f"cube {cube_id!r} at {pos} overlaps the piece at {(x, y)}"
            if (x, y) in (self.knight, self.princess):
                who = "knight" if (x, y) == self.knight else "princess"
                return f"cube {cube_id!r} at {pos} covers the {who}"
        bottom = [(x, y) for (x, y) in cells if (x, y - 1) not in cells]
        if not any(y == 0 or (x, y - 1) in solid for x, y in bottom):
            return f"cube {cube_id!r} at {pos} would float: nothing under it"
        return None

    def to_file(self) -> dict[str, Any]:
        """The puzzle as a puzzle file's JSON object."""
        grid = [["."] * self.width for _ in range(self.height)]
        for (x, y), kind in self.fixed.items():
            grid[self.height - 1 - y][x] = kind
        for (x, y), fig in ((self.knight, "K"), (self.princess, "P")):
            grid[self.height - 1 - y][x] = fig
        return {
            "id": self.id,
            "title": self.title,
            "practice": self.practice,
            "board": ["".join(r) for r in grid],
            "cubes": [{"id": c.id, "shape": c.shape} for c in self.cubes],
        }


def find_path(puzzle: Puzzle, solid: Mapping[Cell, str]) -> list[Cell] | None:
    """The knight's shortest path to the princess (cells, knight first) on a board whose solid
    cells are ``solid``, by the walking rules of this module's docstring; None if there is none."""
    w, h = puzzle.width, puzzle.height

    def spot(x: int, y: int) -> bool:
        return 0 <= x < w and 0 < y < h and (x, y) not in solid and (x, y - 1) in solid

    start, goal = puzzle.knight, puzzle.princess
    if not (spot(*start) and spot(*goal)):
        return None
    came: dict[Cell, Cell | None] = {start: None}
    todo = deque([start])
    while todo:
        x, y = here = todo.popleft()
        if here == goal:
            path = [here]
            while (prev := came[path[-1]]) is not None:
                path.append(prev)
            return path[::-1]
        nxt = [(x - 1, y), (x + 1, y)]
        if solid.get((x + 1, y)) == "/":
            nxt.append((x + 1, y + 1))
        if solid.get((x - 1, y)) == "\\":
            nxt.append((x - 1, y + 1))
        below = solid.get((x, y - 1))
        if below == "/":
            nxt.append((x - 1, y - 1))
        elif below == "\\":
            nxt.append((x + 1, y - 1))
        for n in nxt:
            if n not in came and spot(*n):
                came[n] = here
                todo.append(n)
    return None


class _Masks:
    """The board as bit masks (cell ``(x, y)`` is bit ``y * width + x``) for the solver."""

    def __init__(self, puzzle: Puzzle) -> None:
        w, h = puzzle.width, puzzle.height
        self.w, self.full = w, (1 << (w * h)) - 1
        self.left = sum(1 << (y * w) for y in range(h))  # column 0
        self.right = self.left << (w - 1)  # the last column
        self.knight, self.princess = self.bit(puzzle.knight), self.bit(puzzle.princess)

    def bit(self, cell: Cell) -> int:
        return 1 << (cell[1] * self.w + cell[0])

    def of(self, cells: Iterable[Cell]) -> int:
        return sum(self.bit(c) for c in cells)

    def joined(self, solid: int, up: int, down: int) -> bool:
        """Whether the knight reaches the princess (the walking rules, as a flood fill) on a
        board whose solid cells are ``solid``, ``/`` cells ``up`` and ``\\`` cells ``down``."""
        w, left, right = self.w, self.left, self.right
        spots = ~solid & (solid << w) & self.full
        if not (spots & self.knight and spots & self.princess):
            return False
        up_top, down_top = up << w, down << w  # the spots on top of stairs
        reach = self.knight
        while True:
            grown = (
                reach
                | (
                    (((reach << 1) & ~left) | ((reach >> 1) & ~right))  # walk
                    | ((reach << (w + 1)) & ~left & up_top)  # climb a / on the right
                    | ((reach << (w - 1)) & ~right & down_top)  # climb a \ on the left
                    | (((reach & up_top) >> (w + 1)) & ~right)  # down a / to the left
                    | (((reach & down_top) >> (w - 1)) & ~left)  # down a \ to the right
                )
                & spots
            )
            if grown & self.princess:
                return True
            if grown == reach:
                return False
            reach = grown


def solve(puzzle: Puzzle, limit: int = 2) -> list[dict[str, Cell]]:
    """Every placement of all the cubes that builds a path, up to ``limit`` of them.

    Exhaustive: every cube at every position it fits, each placement of the whole set visited
    once -- in the order of the cubes' bottom rows (then of the cubes), since a cube can rest
    only on a cube whose bottom row is lower (shapes stand on their bottom row), so each cube is
    supported by the ones before it. The one pruning is exact: once every cube still to place
    lies above the row under a figure, that cell is final and must be solid. So an answer of
    one placement proves the puzzle has exactly one solution.
    """
    m = _Masks(puzzle)
    cubes = puzzle.cubes
    reserved = m.knight | m.princess
    fixed = m.of(puzzle.fixed)
    up0 = m.of(c for c, k in puzzle.fixed.items() if k == "/")
    down0 = m.of(c for c, k in puzzle.fixed.items() if k == "\\")
    # the cells under each figure, with the row that makes each final
    needs = [(y - 1, m.bit((x, y - 1))) for x, y in (puzzle.knight, puzzle.princess) if y > 0]
    if puzzle.knight[1] == 0 or puzzle.princess[1] == 0:
        return []  # a figure on row 0 stands on the table, which is water
    # every position where each cube lies inside the board, on cells free of fixed pieces and figures
    cands: list[list[tuple[int, Cell, int, int, int, int]]] = []
    for c in cubes:
        opts = []
        for y in range(puzzle.height - c.height + 1):
            for x in range(puzzle.width - c.width + 1):
                cells = c.at((x, y))
                mask = m.of(cells)
                if mask & (fixed | reserved):
                    continue
                under = m.of((px, py - 1) for (px, py) in cells if py > 0 and (px, py - 1) not in cells)
                up = m.of(p for p, k in cells.items() if k == "/")
                down = m.of(p for p, k in cells.items() if k == "\\")
                opts.append((y, (x, y), mask, under, up, down))
        cands.append(opts)
    placed: list[Cell | None] = [None] * len(cubes)
    found: list[dict[str, Cell]] = []
    nodes = 0

    def search(last: tuple[int, int], solid: int, up: int, down: int, left: int) -> None:
        nonlocal nodes
        if left == 0:
            if m.joined(solid, up, down):
                found.append({c.id: placed[i] for i, c in enumerate(cubes)})  # type: ignore[misc]
            return
        for i in range(len(cubes)):
            if placed[i] is not None:
                continue
            for y, pos, mask, under, u, d in cands[i]:
                if (y, i) <= last or mask & solid or (y > 0 and not under & solid):
                    continue
                if any(y > row and not bit & solid for row, bit in needs):
                    break  # candidates are by row: every later one lies higher still
                nodes += 1
                if nodes > MAX_NODES:
                    raise ValueError(
                        f"puzzle {puzzle.id!r}: the solver gave up after {MAX_NODES:,} placements; "
                        "fill more of the board with fixed pieces"
                    )
                placed[i] = pos
                search((y, i), solid | mask, up | u, down | d, left - 1)
                placed[i] = None
                if len(found) >= limit:
                    return

    search((-1, -1), fixed, up0, down0, len(cubes))
    return found


def _describe(solution: Mapping[str, Cell]) -> str:
    return ", ".join(f"{k} at {v}" for k, v in solution.items())


def parse_puzzle(data: object, *, where: str = "puzzle") -> Puzzle:
    """Validate a puzzle file's JSON object and prove it has exactly one solution.

    Every refusal is a ``ValueError`` of one line starting with ``where``: the field and its
    allowed range, or ``two solutions: ...`` / ``no solution: ...``.
    """
    if not isinstance(data, dict):
        raise ValueError(f"{where}: a puzzle file holds one JSON object, not {type(data).__name__}")
    try:
        spec = PuzzleFile.model_validate(data)
    except ValidationError as exc:
        raise ValueError(f"{where}: {_validation_line(exc)}") from None
    height, width = len(spec.board), len(spec.board[0])
    fixed: dict[Cell, str] = {}
    figures: dict[str, Cell] = {}
    for r, row in enumerate(spec.board):
        y = height - 1 - r
        for x, ch in enumerate(row):
            if ch in SOLID:
                fixed[(x, y)] = ch
            elif ch in "KP":
                figures[ch] = (x, y)
    cubes = tuple(
        Cube(
            c.id,
            tuple(
                (dx, len(c.shape) - 1 - r, ch)
                for r, row in enumerate(c.shape)
                for dx, ch in enumerate(row)
                if ch != "."
            ),
        )
        for c in spec.cubes
    )
    pz = Puzzle(spec.id, spec.title, spec.practice, width, height, fixed, figures["K"], figures["P"], cubes)
    sols = solve(pz, limit=2)
    if not sols:
        raise ValueError(
            f"{where}: no solution: no placement of the {len(cubes)} cubes builds a path from the "
            "knight to the princess; a puzzle needs exactly one"
        )
    if len(sols) > 1:
        raise ValueError(
            f"{where}: two solutions: {_describe(sols[0])}; and {_describe(sols[1])}; "
            "a puzzle needs exactly one"
        )
    return replace(pz, solution=sols[0])


def _validation_line(exc: ValidationError) -> str:
    """One line from pydantic: a validator's own message, else ``field = value: rule``."""
    err = exc.errors()[0]
    msg = str(err.get("msg", "invalid"))
    if msg.startswith("Value error, "):
        return msg.removeprefix("Value error, ")
    loc = ".".join(str(x) for x in err.get("loc", ())) or "input"
    if err.get("type") == "missing":
        return f"{loc}: missing; every field of a puzzle file is required (docs/camelot.md)"
    if err.get("type") == "extra_forbidden":
        allowed = "id, title, practice, board, cubes" if "." not in loc else "id, shape"
        return f"{loc}: unknown field; allowed: {allowed}"
    return f"{loc} = {_short(err.get('input'))}: {msg}"


def read_puzzle_text(path: str | Path, *, option: str = "--check") -> str:
    """The text of a puzzle file: one line naming ``option`` for a missing file, a folder, a file
    larger than :data:`MAX_FILE_BYTES`, or one that is not UTF-8 text."""
    p = Path(path)
    where = f"{option} = {str(path)!r}"
    if not str(path).strip():
        raise ValueError(f"{option}: give a puzzle file (JSON, docs/camelot.md)")
    if not p.exists():
        raise ValueError(f"{where}: no such file")
    if not p.is_file():
        raise ValueError(f"{where}: not a regular file; give a puzzle file (JSON)")
    try:
        size = p.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ValueError(
                f"{where}: {size:,} bytes; a puzzle file is at most {MAX_FILE_BYTES // 1024} KiB"
            )
        with p.open("rb") as fh:
            raw = fh.read(MAX_FILE_BYTES + 1)
    except OSError as exc:
        raise ValueError(f"{where}: {exc.strerror or exc}") from None
    if len(raw) > MAX_FILE_BYTES:
        raise ValueError(f"{where}: more than {MAX_FILE_BYTES // 1024} KiB; a puzzle file is at most that")
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{where}: not a UTF-8 text file; give a puzzle file (JSON)") from None


def load_puzzle(path: str | Path, *, option: str = "--check") -> Puzzle:
    """Read, validate and solve a puzzle file (one-line ``ValueError`` naming ``option``)."""
    text = read_puzzle_text(path, option=option)
    where = f"{option} = {str(path)!r}"
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise ValueError(f"{where}: not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except RecursionError:
        raise ValueError(f"{where}: not a puzzle file (JSON nested too deeply)") from None
    return parse_puzzle(data, where=where)


#: The most puzzle files :func:`load_puzzles` reads from one folder.
MAX_FOLDER_FILES = 200


def load_puzzles(path: str | Path, *, option: str = "--check") -> list[Puzzle]:
    """The puzzles of a puzzle file, or of every ``*.json`` file of a folder (sorted by name;
    e.g. a study's own library), each validated and solved by :func:`load_puzzle`. One-line
    ``ValueError`` naming ``option`` and the file: a bad puzzle, a folder without ``*.json``
    files or with more than :data:`MAX_FOLDER_FILES`, two files with the same ``id``."""
    p = Path(path)
    if not (str(path).strip() and p.is_dir()):
        return [load_puzzle(path, option=option)]
    files = sorted(f for f in p.iterdir() if f.name.endswith(".json"))
    where = f"{option} = {str(path)!r}"
    if not files:
        raise ValueError(f"{where}: a folder with no *.json puzzle file")
    if len(files) > MAX_FOLDER_FILES:
        raise ValueError(f"{where}: {len(files)} *.json files; a folder holds at most {MAX_FOLDER_FILES}")
    found: dict[str, Path] = {}
    out = []
    for f in files:
        pz = load_puzzle(f, option=option)
        if pz.id in found:
            raise ValueError(f"{option} = {str(f)!r}: id {pz.id!r} is also the id of {found[pz.id].name}")
        found[pz.id] = f
        out.append(pz)
    return out


@cache
def library() -> dict[str, Puzzle]:
    """The puzzles shipped with hrclab (``hrclab/scenarios/camelot/puzzles/*.json``), by id:
    the practice puzzles first, then the study's, each group by id."""
    folder = resources.files("hrclab.scenarios.camelot") / "puzzles"
    found: list[Puzzle] = []
    for entry in sorted(folder.iterdir(), key=lambda e: e.name):
        if entry.name.endswith(".json"):
            data = json.loads(entry.read_text(encoding="utf-8"))
            found.append(parse_puzzle(data, where=f"puzzle library: {entry.name}"))
    found.sort(key=lambda p: (not p.practice, p.id))
    return {p.id: p for p in found}


def get_puzzle(puzzle_id: str) -> Puzzle:
    """The library's puzzle ``puzzle_id`` (one line naming the library's ids otherwise)."""
    lib = library()
    if puzzle_id not in lib:
        raise ValueError(f"puzzle = {_short(puzzle_id)}: not in the library; allowed: {', '.join(lib)}")
    return lib[puzzle_id]


# --------------------------------------------------------------------------------------------
# Judging a placement and the task model's actions (CM Table 2)
# --------------------------------------------------------------------------------------------


def check(puzzle: Puzzle, cube: str, position: Cell) -> bool:
    """Whether ``cube`` at ``position`` is where the puzzle's unique solution puts it."""
    puzzle.cube(cube)
    return tuple(position) == puzzle.solution[cube]


@dataclass(frozen=True)
class Placement:
    """One human turn: which cube went where, whether the puzzle judged it correct, and the
    task model's action it counts as (``docs/camelot.md``): correct -> ``good``, wrong -> ``bad``,
    a skipped turn (no cube) -> ``wait``."""

    cube: str | None
    position: Cell | None
    correct: bool | None

    @property
    def action(self) -> Literal["good", "wait", "bad"]:
        return action_of(self)

    @staticmethod
    def skip() -> Placement:
        """A turn the participant skipped (CM §5.3.1: "decide to skip their turn")."""
        return Placement(None, None, None)

    def to_dict(self) -> dict[str, Any]:
        """The record a log keeps: ``{"action", "cube", "x", "y", "correct"}`` (None on a skip)."""
        x, y = self.position if self.position is not None else (None, None)
        return {"action": self.action, "cube": self.cube, "x": x, "y": y, "correct": self.correct}


def judge(puzzle: Puzzle, cube: str, position: Cell) -> Placement:
    """The placement of ``cube`` at ``position`` as the puzzle judges it (:func:`check`)."""
    pos = (int(position[0]), int(position[1]))
    return Placement(cube, pos, check(puzzle, cube, pos))


def action_of(placement: Placement | None) -> Literal["good", "wait", "bad"]:
    """The task model's human action (CM Eq. 10) of a turn: a correct placement is ``good``, a
    wrong one ``bad``, a skip (``None`` or :meth:`Placement.skip`) ``wait``."""
    if placement is None or placement.cube is None:
        return "wait"
    return "good" if placement.correct else "bad"


class Board:
    """A puzzle in play: which cubes are where (the live session's board).

    :attr:`state` is the task model's ``(placed, wrong)``: cubes at their solution's position and
    cubes elsewhere. The robot's reactions (CM Eq. 11) act on it as in the paper's study
    (CM §5.3.1, Fig. 3): ``correct`` removes a wrong cube (:meth:`to_remove`), ``good`` places the
    next cube of the solution (:meth:`next_cube`), ``wait`` does nothing.
    """

    def __init__(self, puzzle: Puzzle) -> None:
        self.puzzle = puzzle
        self.positions: dict[str, Cell] = {}
        self.history: list[dict[str, Any]] = []

    def solid(self) -> dict[Cell, str]:
        """Every solid cell: the fixed pieces and the cubes on the board."""
        cells = dict(self.puzzle.fixed)
        for cid, pos in self.positions.items():
            cells.update(self.puzzle.cube(cid).at(pos))
        return cells

    @property
    def reserve(self) -> list[str]:
        """The cubes not on the board, in the puzzle's order."""
        return [c.id for c in self.puzzle.cubes if c.id not in self.positions]

    @property
    def correct(self) -> list[str]:
        return [c for c, p in self.positions.items() if self.puzzle.solution[c] == p]

    @property
    def wrong(self) -> list[str]:
        return [c for c, p in self.positions.items() if self.puzzle.solution[c] != p]

    @property
    def state(self) -> tuple[int, int]:
        """``(placed, wrong)``: the task model's board (``docs/camelot.md``)."""
        return len(self.correct), len(self.wrong)

    @property
    def solved(self) -> bool:
        return len(self.correct) == len(self.puzzle.cubes)

    def fits(self, cube: str, position: Cell) -> str | None:
        """Why ``cube`` cannot go at ``position`` now (it is on the board, or does not fit), or None."""
        self.puzzle.cube(cube)
        if cube in self.positions:
            return f"cube {cube!r} is already on the board at {self.positions[cube]}"
        return self.puzzle.fits(cube, (int(position[0]), int(position[1])), self.solid())

    def place(self, cube: str, position: Cell, *, by: str = "human") -> Placement:
        """Put ``cube`` from the reserve at ``position``; its :class:`Placement` (a one-line
        ``ValueError`` if it does not fit: the board is unchanged)."""
        pos = (int(position[0]), int(position[1]))
        why = self.fits(cube, pos)
        if why is not None:
            raise ValueError(why)
        move = judge(self.puzzle, cube, pos)
        self.positions[cube] = pos
        self.history.append({"by": by, "event": "place", **move.to_dict()})
        return move

    def skip(self, *, by: str = "human") -> Placement:
        """A skipped turn (``wait``); the board is unchanged."""
        move = Placement.skip()
        self.history.append({"by": by, "event": "skip", **move.to_dict()})
        return move

    def resting_on(self, cube: str) -> list[str]:
        """The cubes that would float if ``cube`` were taken away."""
        if cube not in self.positions:
            return []
        rest = {c: p for c, p in self.positions.items() if c != cube}
        solid = dict(self.puzzle.fixed)
        for c, p in rest.items():
            solid.update(self.puzzle.cube(c).at(p))
        out = []
        for c, p in rest.items():
            cells = self.puzzle.cube(c).at(p)
            others = {k: v for k, v in solid.items() if k not in cells}
            if self.puzzle.fits(c, p, others) is not None:
                out.append(c)
        return out

    def remove(self, cube: str, *, by: str = "human") -> None:
        """Take ``cube`` off the board back to the reserve (refused while another cube rests on it)."""
        self.puzzle.cube(cube)
        if cube not in self.positions:
            raise ValueError(f"cube {cube!r} is not on the board")
        above = self.resting_on(cube)
        if above:
            raise ValueError(f"cube {cube!r} holds up cube {above[0]!r}: remove that one first")
        pos = self.positions.pop(cube)
        self.history.append(
            {"by": by, "event": "remove", "action": None, "cube": cube, "x": pos[0], "y": pos[1]}
        )

    def to_remove(self) -> str | None:
        """The cube the robot's ``correct`` removes: a wrong cube nothing rests on (the last placed
        first), else -- with no wrong cube -- the last correct one nothing rests on; None on an
        empty board."""
        order = list(self.positions)[::-1]
        for pool in (self.wrong, self.correct):
            for c in order:
                if c in pool and not self.resting_on(c):
                    return c
        return None

    def next_cube(self) -> tuple[str, Cell] | None:
        """The cube and position the robot's ``good`` places: the first cube of the reserve, in the
        puzzle's order, whose solution position fits now; None when none does (a wrong cube is
        in the way, or the cube it rests on is not placed yet and no other can go)."""
        solid = self.solid()
        for c in self.reserve:
            pos = self.puzzle.solution[c]
            if self.puzzle.fits(c, pos, solid) is None:
                return c, pos
        return None

    def path(self) -> list[Cell] | None:
        """The knight's path to the princess on the board as it is (the solved board has one)."""
        return find_path(self.puzzle, self.solid())


def library_entries(puzzles: Iterable[Puzzle]) -> list[dict[str, Any]]:
    """``[{"id", "cubes", "practice"}, ...]``: what ``hrclab camelot puzzles --json`` prints."""
    return [{"id": p.id, "cubes": len(p.cubes), "practice": p.practice} for p in puzzles]
