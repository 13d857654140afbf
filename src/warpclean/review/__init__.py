"""Review what was cleaned: a USD review stage (raw beside refined), a before/after report, pictures of the motion,
and the refined motion back on the rig it came from (`warpclean.io.retarget_inverse`)."""

from .colors import RAW_COLORS, REFINED_COLORS, role_color
from .report import write_report
from .stage import read_review_stage, write_review_stage

__all__ = ["RAW_COLORS", "REFINED_COLORS", "role_color", "write_report", "read_review_stage", "write_review_stage"]
