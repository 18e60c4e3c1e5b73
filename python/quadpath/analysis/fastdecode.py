"""Vectorised decoders for the common fixed-layout messages (filled in later)."""


def make_fast_collector(channel, group):
    return None
