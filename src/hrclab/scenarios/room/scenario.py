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
        ros="hrclab.ros.node:run_room",
        aliases=("boxes",),
    )
)
