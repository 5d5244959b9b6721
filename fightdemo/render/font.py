"""A 5x7 pixel font (capitals, digits, a little punctuation) as lit-cell rectangles, for the player HUD.

Text becomes plain rectangles (:func:`text_cells`), so the HUD draws with the same one quad shader in the window and
offscreen, with no font file or texture to load.
"""

from __future__ import annotations

import numpy as np

GLYPH_W, GLYPH_H = 5, 7
_GLYPHS = {
    "A": "01110 10001 10001 11111 10001 10001 10001",
    "B": "11110 10001 10001 11110 10001 10001 11110",
    "C": "01110 10001 10000 10000 10000 10001 01110",
    "D": "11110 10001 10001 10001 10001 10001 11110",
    "E": "11111 10000 10000 11110 10000 10000 11111",
    "F": "11111 10000 10000 11110 10000 10000 10000",
    "G": "01110 10001 10000 10111 10001 10001 01111",
    "H": "10001 10001 10001 11111 10001 10001 10001",
    "I": "01110 00100 00100 00100 00100 00100 01110",
    "J": "00111 00010 00010 00010 00010 10010 01100",
    "K": "10001 10010 10100 11000 10100 10010 10001",
    "L": "10000 10000 10000 10000 10000 10000 11111",
    "M": "10001 11011 10101 10101 10001 10001 10001",
    "N": "10001 10001 11001 10101 10011 10001 10001",
    "O": "01110 10001 10001 10001 10001 10001 01110",
    "P": "11110 10001 10001 11110 10000 10000 10000",
    "Q": "01110 10001 10001 10001 10101 10010 01101",
    "R": "11110 10001 10001 11110 10100 10010 10001",
    "S": "01111 10000 10000 01110 00001 00001 11110",
    "T": "11111 00100 00100 00100 00100 00100 00100",
    "U": "10001 10001 10001 10001 10001 10001 01110",
    "V": "10001 10001 10001 10001 10001 01010 00100",
    "W": "10001 10001 10001 10101 10101 10101 01010",
    "X": "10001 10001 01010 00100 01010 10001 10001",
    "Y": "10001 10001 01010 00100 00100 00100 00100",
    "Z": "11111 00001 00010 00100 01000 10000 11111",
    "0": "01110 10001 10011 10101 11001 10001 01110",
    "1": "00100 01100 00100 00100 00100 00100 01110",
    "2": "01110 10001 00001 00010 00100 01000 11111",
    "3": "11111 00010 00100 00010 00001 10001 01110",
    "4": "00010 00110 01010 10010 11111 00010 00010",
    "5": "11111 10000 11110 00001 00001 10001 01110",
    "6": "00110 01000 10000 11110 10001 10001 01110",
    "7": "11111 00001 00010 00100 01000 01000 01000",
    "8": "01110 10001 10001 01110 10001 10001 01110",
    "9": "01110 10001 10001 01111 00001 00010 01100",
    " ": "00000 00000 00000 00000 00000 00000 00000",
    ".": "00000 00000 00000 00000 00000 01100 01100",
    "-": "00000 00000 00000 11111 00000 00000 00000",
    "!": "00100 00100 00100 00100 00100 00000 00100",
    ":": "00000 01100 01100 00000 01100 01100 00000",
    "/": "00001 00010 00010 00100 01000 01000 10000",
    "(": "00010 00100 01000 01000 01000 00100 00010",
    ")": "01000 00100 00010 00010 00010 00100 01000",
}
# per glyph: (row, column) of its lit cells, row 0 at the top
CELLS = {
    ch: np.array(
        [(r, c) for r, row in enumerate(rows.split()) for c, bit in enumerate(row) if bit == "1"], int
    ).reshape(-1, 2)
    for ch, rows in _GLYPHS.items()
}


def text_width(text: str, scale: float) -> float:
    """Pixels the text spans at ``scale`` pixels per font cell (one blank column between glyphs)."""
    return max(len(text) * (GLYPH_W + 1) - 1, 0) * scale


def text_cells(text: str, x: float, y: float, scale: float) -> np.ndarray:
    """(N, 4) rectangles x0, y0, x1, y1 (pixels, y down) of the lit cells of ``text`` with its top left at (x, y).

    Lower-case letters are drawn as capitals; a character the font lacks is drawn as a blank."""
    out = []
    for i, ch in enumerate(text.upper()):
        cells = CELLS.get(ch)
        if cells is None or not len(cells):
            continue
        x0 = x + i * (GLYPH_W + 1) * scale + cells[:, 1] * scale
        y0 = y + cells[:, 0] * scale
        out.append(np.stack([x0, y0, x0 + scale, y0 + scale], axis=1))
    return np.concatenate(out) if out else np.zeros((0, 4))
