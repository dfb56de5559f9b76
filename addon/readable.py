"""Numbers as the panel and the Info line write them: one format for each kind (no bpy)."""


def count(n):
    """1322823 -> '1,322,823'; None -> '—'."""
    return "—" if n is None else "{:,}".format(n)


def duration(seconds):
    """A wall time, three significant digits in the unit that fits: '154 µs', '12.3 ms',
    '1.23 s', '2 min 5 s'; None -> '—'."""
    if seconds is None:
        return "—"
    if seconds < 1e-3:
        return "{:.3g} µs".format(seconds * 1e6)
    if seconds < 1.0:
        return "{:.3g} ms".format(seconds * 1e3)
    if seconds < 60.0:
        return "{:.3g} s".format(seconds)
    minutes, rest = divmod(int(round(seconds)), 60)
    if minutes < 60:
        return "{} min {} s".format(minutes, rest)
    hours, minutes = divmod(minutes, 60)
    return "{} h {} min".format(hours, minutes)


def rate(fps):
    """Frames per second: three significant digits, whole numbers from 100 ('41.2 FPS',
    '1,234 FPS'); None -> '— FPS'."""
    if fps is None:
        return "— FPS"
    return "{:,.0f} FPS".format(fps) if fps >= 100 else "{:.3g} FPS".format(fps)


def size(n_bytes):
    """Memory, three significant digits in the unit that fits: '812 B', '31.5 kB', '5.32 MB',
    '1.25 GB'; None -> '—'."""
    if n_bytes is None:
        return "—"
    for unit, scale in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n_bytes >= scale:
            return "{:.3g} {}".format(n_bytes / scale, unit)
    return "{} B".format(int(n_bytes))
