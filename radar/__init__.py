"""Radar model: FMCW array returns, CFAR, ML angles, the TW I470257 verifier and resolvers.

Nothing here imports highway-env, the tracker or the harness: the input is a list of
:class:`radar.types.ObjectState` in the ego frame.
"""
