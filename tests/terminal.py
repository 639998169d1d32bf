"""Processes that tests send Ctrl-C to, started as from a terminal."""

import signal


def ctrl_c_as_in_a_terminal() -> None:
    """`preexec_fn` of such a process: SIGINT at its default, whatever the suite inherited.

    A suite started as a background job of a shell without job control inherits SIGINT ignored,
    and so would every process it starts (which coop-pin then rightly leaves ignored, as `nohup`
    leaves SIGHUP): a test's SIGINT would do nothing.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)
