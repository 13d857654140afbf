"""Newton-side helpers: the character asset loaded into a ModelBuilder."""

from .character_model import CharacterIndices, add_character, standing_root_height

__all__ = ["CharacterIndices", "add_character", "standing_root_height"]
