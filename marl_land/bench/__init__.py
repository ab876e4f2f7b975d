"""Benchmarks that print figures: ``marl-land bench {physics,render,control,perception,detector}``.

They measure; they never assert. Timings on shared machines are noisy, so each reports medians over
repeats and ratios taken within the same run.
"""
