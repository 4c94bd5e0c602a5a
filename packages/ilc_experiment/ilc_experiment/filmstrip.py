"""Frames of the motion video and what is made of them: the animation and the filmstrip PNG.

:func:`compose_frame` puts the rendered views (one per run, same camera, same time) side by
side, each titled with its run and the time and above a panel of torque bars: one bar per joint,
commanded torque / effort limit, the limit marked at +-1, the bar green below 90 % of the limit,
orange up to it and red when the joint saturates. :func:`write_animation` writes an animated
WebP (or GIF when Pillow has no WebP encoder); :func:`write_filmstrip` a PNG of evenly spaced
frames. Pillow only (no ROS, no MuJoCo).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw, ImageFont, features

ROW_PX = 16
TITLE_PX = 18
BACKGROUND = (255, 255, 255)
TEXT = (20, 20, 20)
OK_COLOR = (46, 160, 67)
NEAR_COLOR = (230, 140, 20)
SAT_COLOR = (214, 39, 40)
#: The bar's full half-width is this multiple of the limit (a saturating command shows past it).
BAR_RANGE = 1.5


@dataclass(frozen=True)
class ViewState:
    """One run at one frame time: rendered image ``(H, W, 3)`` uint8, torques N m ``(n,)``."""

    label: str
    image: np.ndarray
    tau: np.ndarray
    limits: np.ndarray
    saturated: np.ndarray


def _font(size: int) -> ImageFont.ImageFont:
    try:
        return ImageFont.load_default(size=size)
    except TypeError:  # Pillow without FreeType: the fixed bitmap font
        return ImageFont.load_default()


def bar_color(ratio: float, saturated: bool) -> tuple[int, int, int]:
    """Red when saturated, orange at >= 90 % of the limit, else green."""
    if saturated:
        return SAT_COLOR
    return NEAR_COLOR if abs(ratio) >= 0.9 else OK_COLOR


def torque_panel(width: int, joint_names: tuple[str, ...], tau: np.ndarray, limits: np.ndarray,
                 saturated: np.ndarray) -> Image.Image:
    """Bars of tau / limit per joint (see module docstring), ``width`` px wide."""
    n = len(joint_names)
    img = Image.new("RGB", (width, n * ROW_PX + 4), BACKGROUND)
    d = ImageDraw.Draw(img)
    font = _font(11)
    name_w, value_w = min(124, width // 3), 44
    x0, x1 = name_w, width - value_w
    mid, half = (x0 + x1) / 2, (x1 - x0) / 2
    for j, name in enumerate(joint_names):
        y = 2 + j * ROW_PX
        ratio = float(tau[j] / limits[j])
        shown = float(np.clip(ratio, -BAR_RANGE, BAR_RANGE))
        color = bar_color(ratio, bool(saturated[j]))
        d.text((2, y + 1), name[:20], fill=TEXT, font=font)
        d.rectangle([x0, y + 3, x1, y + ROW_PX - 3], fill=(238, 238, 238))
        end = mid + shown / BAR_RANGE * half
        d.rectangle([min(mid, end), y + 3, max(mid, end), y + ROW_PX - 3], fill=color)
        for sgn in (-1, 1):
            xl = mid + sgn * half / BAR_RANGE
            d.line([xl, y + 1, xl, y + ROW_PX - 1], fill=(0, 0, 0), width=1)
        d.line([mid, y + 2, mid, y + ROW_PX - 2], fill=(120, 120, 120), width=1)
        d.text((x1 + 4, y + 1), f"{ratio:+.2f}", fill=color if saturated[j] else TEXT, font=font)
    return img


def compose_frame(views: list[ViewState], joint_names: tuple[str, ...], time_s: float
                  ) -> Image.Image:
    """The views side by side, each titled ``label  t = ... s`` above its torque bars."""
    font = _font(13)
    cols = []
    for v in views:
        h, w = v.image.shape[:2]
        panel = torque_panel(w, joint_names, v.tau, v.limits, v.saturated)
        col = Image.new("RGB", (w, TITLE_PX + h + panel.height), BACKGROUND)
        d = ImageDraw.Draw(col)
        sat = " SATURATED" if np.any(v.saturated) else ""
        d.text((4, 2), f"{v.label}   t = {time_s:5.2f} s", fill=TEXT, font=font)
        if sat:
            d.text((w - 90, 2), sat.strip(), fill=SAT_COLOR, font=font)
        col.paste(Image.fromarray(v.image), (0, TITLE_PX))
        col.paste(panel, (0, TITLE_PX + h))
        cols.append(col)
    gap = 6
    out = Image.new("RGB", (sum(c.width for c in cols) + gap * (len(cols) - 1),
                            max(c.height for c in cols)), BACKGROUND)
    x = 0
    for c in cols:
        out.paste(c, (x, 0))
        x += c.width + gap
    return out


def animation_format() -> str:
    """``webp`` when Pillow can write animated WebP, else ``gif``."""
    return "webp" if features.check("webp") else "gif"


def write_animation(frames: list[Image.Image], path: Path, fps: float) -> Path:
    """Animated WebP or GIF (by ``path``'s suffix) looping forever at ``fps`` frames/s."""
    if not frames:
        raise ValueError("no frames to animate")
    ms = max(20, round(1000.0 / fps))
    kw: dict = {"save_all": True, "append_images": frames[1:], "duration": ms, "loop": 0}
    if Path(path).suffix.lower() == ".webp":
        kw.update(quality=80, method=2)
    frames[0].save(path, **kw)
    return Path(path)


def filmstrip_indices(count: int, tiles: int) -> list[int]:
    """``tiles`` frame indices evenly spaced from the first to the last frame."""
    if count <= tiles:
        return list(range(count))
    return sorted({round(i * (count - 1) / (tiles - 1)) for i in range(tiles)})


def write_filmstrip(frames: list[Image.Image], path: Path, tiles: int = 6) -> Path:
    """PNG: ``tiles`` evenly spaced frames stacked top to bottom (each frame already shows both
    runs and its time)."""
    idx = filmstrip_indices(len(frames), tiles)
    if not idx:
        raise ValueError("no frames for the filmstrip")
    scale = 0.5 if frames[0].width > 900 else 1.0
    picked = [frames[i].resize((round(frames[i].width * scale), round(frames[i].height * scale)))
              if scale != 1.0 else frames[i] for i in idx]
    w, h = picked[0].width, picked[0].height
    out = Image.new("RGB", (w, h * len(picked) + 2 * (len(picked) - 1)), (180, 180, 180))
    for k, im in enumerate(picked):
        out.paste(im, (0, k * (h + 2)))
    out.save(path)
    return Path(path)
