"""The 3D Viewport's sidebar as a person uses it: open it, pick the Kd-tree tab, find and press
buttons, open sub-panels.

Buttons are found without knowing the panel's layout: every widget is located by the theme's fill
colours in a screenshot, and a widget is identified the way Blender lets anyone ask it, by
hovering it and pressing Ctrl+C, which copies an operator button's Python command
("bpy.ops.kdcast.build_tree()") to the clipboard. Closed sub-panels are opened by clicking their
header (found by its ">" chevron) until the wanted button shows. A widget's identity is cached by
its pixels, so a button is hovered once per look it has.
"""

import hashlib
import time

import numpy as np

import screen
from screen import Rect

SENTINEL = "kdcast-ui-probe"
TAB_STRIP = 30  # the category tabs sit in the region's rightmost pixels
SCROLL_STEPS = 6  # wheel notches tried to bring a button below the region's end into view


class ButtonNotFound(RuntimeError):
    """The harness could not find a button (not a finding about the add-on)."""


class Sidebar:
    def __init__(self, window):
        self.window = window
        self.theme = window.call("theme")
        self._identities = {}
        self._layout = None
        self._grip = None  # where the sidebar's edge can be grabbed, once found
        window.call("clipboard", SENTINEL)  # each probe puts it back after reading
        widgets = self.theme["widgets"]
        # Operator buttons and toggles share the "tool" fill with number fields and checkboxes:
        # the Ctrl+C probe tells them apart.
        self.button_fills = [widgets[name]["inner"] for name in
                             ("wcol_tool", "wcol_toggle", "wcol_num", "wcol_option")]

    # -- geometry --------------------------------------------------------------------------
    def region(self, fresh=False):
        """The sidebar (the 3D Viewport's UI region) as a screen Rect; zero width when closed."""
        if fresh or self._layout is None:
            self._layout = self.window.call("window_layout")
        layout = self._layout
        area = next(a for a in layout["areas"] if a["type"] == "VIEW_3D")
        return Rect.of(area["regions"]["UI"])

    def content(self):
        """The part of the sidebar that holds panels (without the tab strip)."""
        region = self.region()
        return Rect(region.left, region.top, region.right - TAB_STRIP, region.bottom)

    def panel_area(self, shot):
        """The columns and rows the panels cover, inside the sidebar's content: where the
        panels' own background shows (the region around them lets the viewport through)."""
        content = self.content()
        crop = content.crop(shot)
        back = screen.colour_mask(crop, [self.theme["panel_back"], self.theme["panel_header"]])
        columns = np.flatnonzero(back.mean(axis=0) > 0.05)
        rows = np.flatnonzero(back.mean(axis=1) > 0.3)
        if not len(columns) or not len(rows):
            return content
        return Rect(content.left + columns[0], content.top + rows[0],
                    content.left + columns[-1] + 1, content.top + rows[-1] + 1)

    def look(self):
        """A still screenshot with the pointer parked away from the sidebar."""
        self.window.pointer_away()
        return self.window.wait_until_still()

    # -- opening ---------------------------------------------------------------------------
    def open(self):
        """Open the sidebar (N over the viewport) and its Kd-tree tab (a click on the tab)."""
        if self.region(fresh=True).width < 50:
            viewport = Rect.of(self.window.call("viewport_rect"))
            self.window.move(*viewport.centre)
            self.window.key("n")
            time.sleep(0.5)
            # The region slides open: wait until its rectangle stops changing.
            deadline = time.monotonic() + 10
            previous = None
            while True:
                current = self.region(fresh=True)
                if current.width >= 50 and current == previous:
                    break
                if time.monotonic() > deadline:
                    raise ButtonNotFound("N over the 3D Viewport did not open the sidebar")
                previous = current
                time.sleep(0.3)
        for tab in reversed(self.tabs()):  # add-on tabs come after Blender's own
            self.open_tab(tab)
            if self.find("kdcast.build_tree", open_panels=False) is not None:
                return
        raise ButtonNotFound("no sidebar tab shows the Kd-tree panel's Build Tree button")

    def open_tab(self, tab):
        """Click a category tab until Blender draws it as the active one."""
        active = tuple(self.theme["tab_active"])
        x, y = tab.left + 3, (tab.top + tab.bottom) // 2
        for _ in range(3):
            self.window.click(*tab.centre)
            self.window.pointer_away()
            if tuple(self.window.wait_until_still()[y, x]) == active:
                return
        raise ButtonNotFound("the tab at {} does not open".format(tab))

    def tabs(self):
        region = self.region()
        strip = Rect(region.right - TAB_STRIP, region.top, region.right, region.bottom)
        fills = [self.theme["tab_active"], self.theme["tab_inactive"]]
        return [r for r in screen.widgets(self.look(), strip, fills, min_width=8, min_height=20)
                if r.height > r.width]

    # -- buttons ---------------------------------------------------------------------------
    def widgets(self, shot=None):
        shot = self.look() if shot is None else shot
        # Checkboxes (square, smaller than a row) are never operator buttons: not probed.
        return shot, screen.widgets(shot, self.content(), self.button_fills, min_height=15)

    def identify(self, shot, rect):
        """What Ctrl+C over the widget copies (an operator's Python command), cached by looks."""
        key = (rect.width, rect.height, hashlib.sha1(rect.crop(shot).tobytes()).hexdigest())
        if key in self._identities:
            return self._identities[key]
        # From a neutral spot (so no other widget is still active), onto the widget, Ctrl+C:
        # usually enough, as Blender takes the motion and the key in order.
        self.window.pointer_away()
        copied = self._copy(rect)
        hovered = copied is not None
        if copied is None:  # nothing copied: ask again once Blender shows the widget hovered
            self.window.pointer_away()
            self.window.sync()
            hovered = self._hover(shot, rect)
            copied = self._copy(rect, moved=True)
        self.window.note("probe {}: hovered={} copied={!r}".format(rect, hovered, copied))
        if copied is not None or hovered:  # only an answer Blender surely gave is remembered
            self._identities[key] = copied
        return copied

    def _hover(self, shot, rect, timeout=4.0):
        """Move onto ``rect`` and wait until its fill is drawn lighter (Blender's highlight)."""
        fill = rect.crop(shot).astype(int)
        self.window.move(*rect.centre, settle=0.05)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            now = rect.crop(self.window.screenshot()).astype(int)
            if (now - fill).mean() > 4:  # the whole widget brightens, not one pixel
                return True
            time.sleep(0.05)
        return False

    def _copy(self, rect, moved=False):
        """Ctrl+C over ``rect``: what it put on the clipboard, or None."""
        if not moved:
            self.window.move(*rect.centre, settle=0.05)
        self.window.key("ctrl+c")
        copied = self.window.call("clipboard", SENTINEL)
        if copied == SENTINEL:  # the keys may still be on their way: let Blender catch up
            self.window.sync()
            copied = self.window.call("clipboard", SENTINEL)
        return None if copied == SENTINEL else copied

    def buttons(self, shot=None):
        """{operator idname: Rect} of the operator buttons the sidebar shows now."""
        shot, rects = self.widgets(shot)
        found = {}
        for rect in rects:
            copied = self.identify(shot, rect)
            if copied and copied.startswith("bpy.ops."):
                found.setdefault(copied[len("bpy.ops."):].split("(")[0], rect)
        return found

    def _find_visible(self, idname, below=None, above=None):
        """The Rect of ``idname``'s button among the widgets on screen, and the screenshot
        they were found in (the pointer parked away), or (None, shot)."""
        shot, rects = self.widgets()
        # Widgets that start at the panel's left margin first: operator buttons usually do,
        # number fields of a split layout do not (only the order of the probes depends on it).
        margin = min((r.left for r in rects), default=0)
        for rect in sorted(rects, key=lambda r: (r.left > margin + 2, r.top, r.left)):
            if below is not None and rect.top < below:
                continue
            if above is not None and rect.top >= above:
                continue
            copied = self.identify(shot, rect)
            if copied and copied.startswith("bpy.ops." + idname + "("):
                return rect, shot
        return None, shot

    def headers(self, shot=None):
        """[(Rect of the chevron, is_open)] of the panel headers in the sidebar."""
        shot = self.look() if shot is None else shot
        content = self.content()
        _, rects = self.widgets(shot)
        found = []
        for chevron, is_open in screen.chevrons(shot, content):
            inside_widget = any(r.left <= chevron.left and chevron.right <= r.right and
                                r.top <= chevron.top and chevron.bottom <= r.bottom for r in rects)
            # A header's chevron sits at the panel's left, not at a dropdown's right end.
            if not inside_widget and chevron.left < content.left + content.width // 4:
                found.append((chevron, is_open))
        return found

    def toggle(self, chevron):
        """Click a panel header (beside its chevron) to open or close it."""
        self.window.click(chevron.right + 40, (chevron.top + chevron.bottom) // 2)

    def find(self, idname, open_panels=True):
        """The button of operator ``idname``, opening closed sub-panels (bottom first) to find it."""
        return self._find(idname, open_panels)[0]

    def _find(self, idname, open_panels=True):
        rect, shot = self._find_here(idname, open_panels)
        if rect is not None or not open_panels:
            return rect, shot
        # Below (or above) what the region shows: scroll with the wheel, as a person would.
        for wheel in (5, 4):  # X's wheel down, then up (past where it started)
            for _ in range(SCROLL_STEPS * (1 if wheel == 5 else 2)):
                self.scroll(wheel)
                rect, shot = self._find_visible(idname)
                if rect is not None:
                    return rect, shot
        return None, shot

    def scroll(self, wheel):
        """One wheel notch over the panels (5: down, 4: up)."""
        self.window.move(*self.content().centre)
        self.window.sync()
        self.window.press_here(wheel)
        self.window.sync()

    def _find_here(self, idname, open_panels=True):
        rect, shot = self._find_visible(idname)
        if rect is not None or not open_panels:
            return rect, shot
        closed = [c for c, is_open in self.headers(shot) if not is_open]
        for chevron in sorted(closed, key=lambda c: -c.top):
            self.toggle(chevron)
            below_headers = [c.top for c, _ in self.headers() if c.top > chevron.bottom]
            rect, shot = self._find_visible(idname, below=chevron.bottom,
                                            above=min(below_headers) if below_headers else None)
            if rect is not None:
                return rect, shot
            if not below_headers:  # the last panel: its rows may run past the region's end
                rect, shot = self._find_scrolling(idname)
                if rect is not None:
                    return rect, shot
            self.toggle(chevron)
        return None, shot

    def _find_scrolling(self, idname):
        """Scroll down notch by notch looking for the button; back up when it is not there."""
        shot = None
        for _ in range(SCROLL_STEPS):
            self.scroll(5)
            rect, shot = self._find_visible(idname)
            if rect is not None:
                return rect, shot
        for _ in range(SCROLL_STEPS):
            self.scroll(4)
        return None, shot

    def press(self, idname):
        """Click the button of operator ``idname`` (e.g. "kdcast.build_tree")."""
        rect, shot = self._find(idname)
        if rect is None:
            raise ButtonNotFound("no button for {} in the sidebar".format(idname))
        # Press only once Blender shows the button hovered: a click it has not seen the pointer
        # arrive for can go astray while it is busy drawing.
        self._hover(shot, rect)
        self.window.press_here()
        return rect

    def resize(self, delta):
        """Drag the sidebar's left edge ``delta`` pixels left (negative: right); the new Rect.

        The edge's grip lies a few pixels inside the region, beside the panels: the drag starts
        at successive offsets until the region follows. Only beside a panel's body: the region
        overlaps the viewport, so where no panel is drawn the press goes to the viewport (a box
        select), and on a header it drags the panel.
        """
        region = self.region(fresh=True)
        shot = self.look()
        heights = self._grip_heights(shot)
        if not heights:  # the panels scrolled away: back to the region's top, as a person would
            for _ in range(SCROLL_STEPS):
                self.scroll(4)
            shot = self.look()
            heights = self._grip_heights(shot)
        offsets = [self._grip] if self._grip else []
        for y in heights + [region.top + 60]:
            for offset in offsets + list(range(4, 16, 2)):
                self.window.drag((region.left + offset, y), (region.left + offset - delta, y))
                self.window.pointer_away()
                self.window.wait_until_still()
                resized = self.region(fresh=True)
                if resized != region:
                    self._grip = offset
                    return resized
        self.window.save(shot, "sidebar-resize-failed")
        raise ButtonNotFound("could not grab the sidebar's edge to resize it (tried at y={} "
                             "beside {}; the screen before: sidebar-resize-failed.png)"
                             .format(heights, region))

    def _grip_heights(self, shot, margin=18):
        """Up to three screen rows beside a panel at the sidebar's left edge, at least ``margin``
        pixels from a panel header's chevron: where a drag grabs the edge. (The theme draws
        headers and bodies in one colour: the chevrons tell the headers.)"""
        content = self.content()
        left = Rect(content.left, content.top, min(content.left + 40, content.right),
                    content.bottom)
        panel = screen.colour_mask(left.crop(shot), [self.theme["panel_back"]]).mean(axis=1) > 0.5
        rows = np.arange(left.top, left.bottom)[panel]
        for chevron, _ in self.headers(shot):
            middle = (chevron.top + chevron.bottom) // 2
            rows = rows[np.abs(rows - middle) > margin]
        if not len(rows):
            return []
        picks = rows[np.linspace(0, len(rows) - 1, num=min(3, len(rows))).astype(int)]
        return list(dict.fromkeys(int(y) for y in picks))

    def open_all(self):
        """Open every closed panel (bottom first, so the headers above stay where they are)."""
        for chevron, is_open in sorted(self.headers(), key=lambda item: -item[0].top):
            if not is_open:
                self.toggle(chevron)
