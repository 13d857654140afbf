"""The character a clip carries: written into the clip's own layer, so the clip opens wherever it is copied.

Layout added to a clip (or review) layer by `embed_characters`::

    def Xform "Clip"
        def "<character>" (references = </Characters/Humanoid>)    # an internal reference: no file to find
    class "Characters"                                              # abstract: neither drawn nor simulated
        def SkelRoot "Humanoid" (customData = {dictionary warpclean = {character, sha256, source}})
            ...                                                     # the asset's default prim, copied

usdview, Blender, Maya and Houdini compose an internal reference like any other, without warpclean. `character` is
the asset's name, `sha256` the digest of the copied prim as text (its version), `source` the asset's file name.

Reading (`simulated_asset`): a clip carrying warpclean's humanoid is simulated with the bundled file; one carrying
another character (a custom asset) with a copy of it written once to the cache (named by its digest); an older clip
referencing its asset by a file path, with that file. When such a path does not resolve on this machine,
`stand_in_layer` points the reference at warpclean's humanoid (the caller checks that the joints are its joints).
"""

from __future__ import annotations

import functools
import hashlib
import os
from pathlib import Path

from pxr import Ar, Sdf, Usd

from ..atomic import atomic_path
from ..errors import InputError
from ..paths import cache_dir, humanoid_asset

CHARACTERS_PRIM = Sdf.Path("/Characters")
INFO_KEY = "warpclean"
STAGE_UNITS = ("upAxis", "metersPerUnit", "kilogramsPerUnit")  # layer metadata a standalone character needs
MASS_UNIT = "kilogramsPerUnit"  # the one of them a clip takes from its asset (it says Z up and metres itself)


def embed_characters(layer: Sdf.Layer, prim_paths: list[str], asset: Path) -> Sdf.Path:
    """Copy `asset`'s default prim into `layer` under the class /Characters and make each prim of `prim_paths`
    (already in `layer`) reference it; returns the copy's path."""
    src = Sdf.Layer.OpenAsAnonymous(str(asset))  # not the registry's: the file as it is now
    if src is None:
        raise InputError(asset, "character asset is not a readable USD layer")
    if not src.defaultPrim or not src.GetPrimAtPath(Sdf.Path.absoluteRootPath.AppendChild(src.defaultPrim)):
        raise InputError(asset, "character asset has no default prim")
    root = Sdf.Path.absoluteRootPath.AppendChild(src.defaultPrim)
    holder = Sdf.CreatePrimInLayer(layer, CHARACTERS_PRIM)
    holder.specifier = Sdf.SpecifierClass
    dest = CHARACTERS_PRIM.AppendChild(src.defaultPrim)
    if not Sdf.CopySpec(src, root, layer, dest):  # remaps the copied relationships (joints' bodies) to `dest`
        raise OSError(f"{asset}: USD could not copy the character into the clip")
    spec = layer.GetPrimAtPath(dest)
    info = dict(src.customLayerData.get(INFO_KEY, {}))
    spec.customData = {INFO_KEY: {"character": str(info.get("character", asset.stem)),
                                  "sha256": character_digest(layer, dest), "source": asset.name}}
    if src.documentation:  # the asset's credits travel with its figures
        spec.documentation = src.documentation
    if src.pseudoRoot.HasInfo(MASS_UNIT):
        layer.pseudoRoot.SetInfo(MASS_UNIT, src.pseudoRoot.GetInfo(MASS_UNIT))
    for p in prim_paths:
        layer.GetPrimAtPath(p).referenceList.Prepend(Sdf.Reference(primPath=dest))
    return dest


def character_digest(layer: Sdf.Layer, prim: Sdf.Path) -> str:
    """sha256 of the character prim `prim` of `layer` as text, copied alone to the root (so the asset's /Humanoid
    and a clip's /Characters/Humanoid compare), without our customData and documentation."""
    alone = _standalone(layer, prim)
    return hashlib.sha256(alone.ExportToString().encode()).hexdigest()


@functools.lru_cache(maxsize=4)
def _asset_digest(path: str, mtime_ns: int, size: int) -> str:
    layer = Sdf.Layer.OpenAsAnonymous(path)
    return character_digest(layer, Sdf.Path.absoluteRootPath.AppendChild(layer.defaultPrim))


def bundled_digest() -> str:
    """The digest of warpclean's humanoid as installed here."""
    asset = humanoid_asset()
    st = asset.stat()
    return _asset_digest(str(asset), st.st_mtime_ns, st.st_size)


def simulated_asset(stage: Usd.Stage, skeleton: Usd.Prim) -> str | None:
    """The character asset file the simulation loads for `skeleton`: None for warpclean's humanoid (carried by the
    clip, or the skeleton is the clip's own), the cached copy of another character the clip carries, or the file an
    older clip references."""
    stack = skeleton.GetPrimStack()
    if not stack:
        return None
    spec = stack[-1]  # the weakest opinion: where the prim is defined
    root = stage.GetRootLayer()
    if spec.layer != root:
        return spec.layer.realPath or None
    if not spec.path.HasPrefix(CHARACTERS_PRIM) or spec.path == CHARACTERS_PRIM:
        return None
    carried = spec.path.GetPrefixes()[1]  # /Characters/<name>
    digest = character_digest(root, carried)
    if digest == bundled_digest():
        return None
    return str(_cached_copy(root, carried, digest))


def _cached_copy(layer: Sdf.Layer, prim: Sdf.Path, digest: str) -> Path:
    """The character at `prim` of `layer` as a standalone asset in the cache (written once: named by its digest)."""
    out = cache_dir() / "characters" / f"{prim.name}-{digest[:16]}.usda"
    if out.is_file():
        return out
    alone = _standalone(layer, prim)
    for key in STAGE_UNITS:
        if layer.pseudoRoot.HasInfo(key):
            alone.pseudoRoot.SetInfo(key, layer.pseudoRoot.GetInfo(key))
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        with atomic_path(out) as tmp:
            if not alone.Export(str(tmp)):
                raise OSError("USD could not write the layer")
    except OSError as err:
        raise InputError(out, f"cannot cache the character this clip carries ({err}); set WARPCLEAN_CACHE to a "
                              "writable folder") from None
    return out


def _standalone(layer: Sdf.Layer, prim: Sdf.Path) -> Sdf.Layer:
    """The character prim alone at the root of a new layer, without what `embed_characters` adds to it."""
    alone = Sdf.Layer.CreateAnonymous(".usda")
    dest = Sdf.Path.absoluteRootPath.AppendChild(prim.name)
    Sdf.CopySpec(layer, prim, alone, dest)
    spec = alone.GetPrimAtPath(dest)
    data = dict(spec.customData)
    if INFO_KEY in data:
        del data[INFO_KEY]
        spec.customData = data
    spec.ClearInfo("documentation")
    alone.defaultPrim = prim.name
    return alone


def stand_in_layer(layer: Sdf.Layer) -> tuple[Sdf.Layer | None, list[str]]:
    """For an older clip whose character references name files that do not resolve here: a layer to open the stage
    with, above `layer`, that points them at warpclean's humanoid, and the asset paths it replaced; (None, []) when
    every one resolves. Only prims with a Skeleton child spec (a character in the clip layout) are considered."""
    above, missing = None, []
    resolver = Ar.GetResolver()

    def visit(path: Sdf.Path) -> None:
        nonlocal above
        if not path.IsPrimPath():
            return
        spec = layer.GetPrimAtPath(path)
        if spec is None or "Skeleton" not in spec.nameChildren:
            return
        fixed, broken = [], False
        for ref in spec.referenceList.GetAppliedItems():
            if not ref.assetPath:  # internal: travels with the file
                fixed.append(ref)
                continue
            where = Sdf.ComputeAssetPathRelativeToLayer(layer, ref.assetPath)
            if resolver.Resolve(where):
                fixed.append(Sdf.Reference(where, ref.primPath, ref.layerOffset, ref.customData))
            else:
                broken = True
                missing.append(ref.assetPath)
                fixed.append(Sdf.Reference(humanoid_asset().resolve().as_posix()))
        if broken:
            above = above or Sdf.Layer.CreateAnonymous(".usda")
            Sdf.CreatePrimInLayer(above, path).referenceList.explicitItems = fixed  # replaces the clip's list

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return above, missing


def stand_in_line(path: os.PathLike | str, missing: list[str]) -> str:
    """The one line saying that warpclean's humanoid stood in for a missing character asset."""
    missing = list(dict.fromkeys(missing))
    more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
    return (f"{os.fspath(path)}: character asset {missing[0]!r}{more} not found; loaded with warpclean's own humanoid, "
            "whose joints it animates")
