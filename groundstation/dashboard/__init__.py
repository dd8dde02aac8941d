"""The Rerun dashboard: entity paths and blueprint, live logging, replay, viewers.

A live session's ``.rrd`` is written without the RRD footer (``viewer.py`` says why),
and Rerun's file sink then warns on stderr, once per file, that random access tools may
not work. vtvl reads such files itself and says so in its docs, so that one warning is
silenced here, before ``rerun`` is first imported (its logger reads ``RUST_LOG`` once,
at import). A ``RUST_LOG`` the user set is left alone.
"""

import os

os.environ.setdefault("RUST_LOG", "warn,re_log_encoding::rrd::file_sink=error")
