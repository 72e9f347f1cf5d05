"""The planner service: turns observations into actions.

Agents so far: ``oracle`` (ground truth, a labelled upper bound). The frontier, greedy
semantic and HSG belief planners come with their issues.
"""
