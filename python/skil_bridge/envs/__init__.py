"""Env servers shipped with skil_bridge (``reach``: a numpy test task)."""
