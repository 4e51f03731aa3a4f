"""Experiments of the POS suite: recorder, orchestrator, metrics and summaries."""
