"""The flight report: one self-contained HTML page from a recording folder (`avoidd report`).

`events` is what the daemon adds to a recording for it (planning and health events that the
tlog cannot show); `flight` reads a recording into plain data, `figures` turns that into
the report's numbers, `svg` and `page` draw them, all without I/O; `main` reads the folder
and writes the page. Nothing here needs matplotlib: the drone writes the page itself.
"""
