"""Evaluation in the twin: batch (numpy) forms of the tag's DSP and solver, the processing
pipelines, calibration, the measurement campaign, the coverage planner and the driving demo."""
