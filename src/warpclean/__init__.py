"""warpclean: physics-based cleanup of captured human motion.

Data flows one way: io (load_clip) -> analysis (analyze) -> env -> train (clean) -> review.
"""

from ._kernels_path import ensure_kernels_importable

ensure_kernels_importable()

from . import quat  # noqa: E402
from .character import HUMANOID, Character  # noqa: E402
from .clip import CharacterMotion, Clip  # noqa: E402
from .errors import InputError  # noqa: E402
from .io.usd_clip import load_clip, save_clip  # noqa: E402
from .analysis.artifacts import analyze  # noqa: E402

__all__ = ["quat", "HUMANOID", "Character", "CharacterMotion", "Clip", "InputError", "load_clip", "save_clip", "analyze"]

__all__ += ["clean", "CleanConfig", "clean_file", "reclean_file", "training_clips", "train_prior"]


def __getattr__(name):
    # The cleanup job pulls in torch, newton and rsl-rl: imported on first use, not with the package.
    if name == "clean":
        from .train.clean import clean

        return clean
    if name in ("clean_file", "reclean_file"):
        from .train import file_job

        return getattr(file_job, name)
    if name in ("training_clips", "train_prior"):
        from .prior import train as prior_train, training_set

        return getattr(training_set if name == "training_clips" else prior_train, name)
    if name == "CleanConfig":
        from .train.config import CleanConfig

        return CleanConfig
    raise AttributeError(f"module 'warpclean' has no attribute {name!r}")
