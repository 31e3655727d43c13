"""A Dask worker preload: the worker ignores Ctrl-C.

A terminal's Ctrl-C goes to its whole foreground process group, the LocalCluster's worker
processes too; each would print a traceback over the progress line. The campaign's client
stops them itself, in order, once it has flushed its rows. Imported by the worker at its start
(``distributed.worker.preload``), in its main thread, where a signal handler may be set; for
``dask worker`` processes of your own: ``--preload flightnode.campaign.quiet``.
"""

import signal
import threading

if threading.current_thread() is threading.main_thread():
    signal.signal(signal.SIGINT, signal.SIG_IGN)
