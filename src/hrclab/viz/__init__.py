"""Plots and drawings (matplotlib, Agg backend): game trees, sweep figures, Gantt charts."""
