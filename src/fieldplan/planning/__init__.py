"""Potential fields, certified motion checks and the planner."""
