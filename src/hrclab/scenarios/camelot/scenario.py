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
        ros="hrclab.ros.node:run_camelot",
    )
)
