"""Scenario files, their schema and the highway-env world (see the closed-loop issue)."""
