"""Deadline statistics of a paced run: their home is :mod:`pos_analysis.deadline` (the
summary reads them from a recording, a layer below the loop); here for the loop's callers."""

from pos_analysis.deadline import DeadlineStats, deadline_stats, longest_run

__all__ = ['DeadlineStats', 'deadline_stats', 'longest_run']
