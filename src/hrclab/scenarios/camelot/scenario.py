"""The Camelot Jr. cube puzzle's entry in the scenario registry (:mod:`hrclab.scenarios.registry`)."""

from hrclab.scenarios.registry import Scenario, register

SCENARIO = register(
    Scenario(
        name="camelot",
        order=10,
        title="The Camelot Jr. cube puzzle: a human and a slower robot build a path",
        paper="Zakaria et al. 2021, changeable metrics (CM §4-5)",
        docs="camelot.md",
        agents=("human", "robot"),
        config="hrclab.scenarios.camelot.config:CamelotConfig",
        make="hrclab.scenarios.camelot.task:CamelotTask",
        envs={"hrclab/Camelot-v0": "hrclab.envs.camelot:CamelotEnv"},
        live="hrclab.study.camelot_live:SPEC",
        human_model="hrclab.scenarios.camelot.humans:CamelotModelFile",
        report="hrclab.scenarios.camelot.report:report",
        figures="hrclab.viz.camelot:make_figures",
        cli="hrclab.cli.camelot:app",
        cli_help="The Camelot Jr. cube-puzzle study (Zakaria et al. 2021).",
        cli_commands={  # the first paragraph of each command's help (tests/cli/test_cli_index.py)
            "tree": "The one-iteration game tree: utilities (CM Eq. 12) at each terminal node and the SPNE "
            "reaction.",
            "replay": "Replay a recorded session (CM Table 3) under any policy: robot reactions and total "
            "time.",
            "sweep": "Sweep settings x (I1, I2) cells x policies; one row per (cubes, t_h, t_r, I1, I2, "
            "policy).",
            "figures": "PNGs like CM Figs. 7 and 8, and the C3-vs-C* map (needs Cstar in the sweep).",
            "puzzles": "The puzzle library (CM §5.3.1: two practice puzzles, then the study's), or check "
            "your own.",
            "optimum": "C*'s expected time against the free-reaction optimum on the 65 cells of CM §5.4.3's "
            "grid.",
        },
        ros="hrclab.ros.node:run_camelot",
    )
)
