"""The leader-follower room's entry in the scenario registry (:mod:`hrclab.scenarios.registry`).

Its name before 0.2 was ``boxes`` (the CLI group ``hrclab boxes``), kept as an alias.
"""

from hrclab.scenarios.registry import Scenario, register

SCENARIO = register(
    Scenario(
        name="room",
        order=20,
        title="The four-workspace room: a human who leads or follows and an adaptive robot",
        paper="Noormohammadi-Asl et al., to be a leader or a follower (LF §II-IV)",
        docs="room.md",
        agents=("human", "robot"),
        config="hrclab.scenarios.room.config:RoomConfig",
        make="hrclab.scenarios.room.world:World",
        envs={"hrclab/Room-v0": "hrclab.envs.room:RoomEnv"},
        parallel_env="hrclab.envs.room:room_parallel_env",
        live="hrclab.study.room_live:SPEC",
        human_model="hrclab.scenarios.room.fitted:RoomModelFile",
        report="hrclab.scenarios.room.report:report",
        figures="hrclab.scenarios.room.report:figures_from_files",
        cli="hrclab.cli.room:app",
        cli_help="The four-workspace leader-follower room (Noormohammadi-Asl et al.).",
        cli_commands={  # the first paragraph of each command's help (tests/cli/test_cli_index.py)
            "run": "One case: one row per repetition with the LF Table I columns.",
            "table": "LF Table I: 9 cases with adaptation + 3 baseline cases, means over reps, paper's "
            "order.",
            "plan": "The offline (first) plan of the default configuration, task by task, and its makespan.",
            "bench": "Median / p95 wall time of one planning step (allocation + schedule) and optimal "
            "fraction.",
            "animate": "Animate one episode (room from above) as a GIF (--human: a fitted P_follow, "
            "P_error).",
            "figures": "Figs. 7-9 and a Gantt chart from a `room table` result (and its .series.json), or "
            "the heat maps of a `room grid` result.",
            "findings": "The paper's four findings: two means, a 95 % interval of their difference, held or "
            "not.",
            "grid": "The adaptive robot and the baseline over a P_follow x P_error grid: one row per "
            "episode.",
        },
        ros="hrclab.ros.node:run_room",
        aliases=("boxes",),
    )
)
