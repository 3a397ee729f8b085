"""The live page: watch a run and change its controller over the network (thesis 4.2).

``cosim run CONFIG --live`` serves the page from a process of its own while the loop runs;
``cosim scope RUN_DIR`` serves it for a run directory. See docs/live.md.
"""

from cosim.live.args import add_live_arguments, monitor_from_args

__all__ = ["add_live_arguments", "monitor_from_args"]
