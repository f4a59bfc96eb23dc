# Type stubs of the colonray module (src/python; docs/python.md).
from os import PathLike
from typing import Any, Literal, Mapping, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

__version__: str

StrPath = Union[str, PathLike[str]]
SceneValue = Union[bool, int, float, str, Sequence[Any], Mapping[str, Any], npt.ArrayLike]

class Error(RuntimeError):
    """Base of every error colonray raises on purpose."""

class InvalidInput(Error, ValueError):
    """A value given by the user (argument, scene value, data) is not acceptable."""

class SceneError(InvalidInput):
    """A scene or an override is wrong; the message names the place and the key."""

class IoError(Error, OSError):
    """Reading or writing a file failed, or a file is malformed; the message names it."""

class InternalError(Error):
    """An internal invariant does not hold: a bug in colonray (please report)."""

class Volume:
    """A float32 HU volume with LPS world geometry (array indexed z, y, x; spacing,
    origin in x, y, z order, mm; direction columns are the x, y, z index axes)."""

    def __init__(
        self,
        array: npt.ArrayLike,
        spacing: Sequence[float] = (1.0, 1.0, 1.0),
        origin: Sequence[float] = (0.0, 0.0, 0.0),
        direction: npt.ArrayLike | None = None,
    ) -> None: ...
    @property
    def array(self) -> npt.NDArray[np.float32]:
        """The samples (z, y, x), a read-only view without a copy."""
    @property
    def dims(self) -> tuple[int, int, int]:
        """Samples along x, y, z."""
    @property
    def shape(self) -> tuple[int, int, int]:
        """(z, y, x)."""
    @property
    def spacing(self) -> tuple[float, float, float]: ...
    @property
    def origin(self) -> tuple[float, float, float]: ...
    @property
    def direction(self) -> npt.NDArray[np.float64]: ...
    def value_range(self) -> tuple[float, float]: ...
    def write(self, path: StrPath, type: str = "float32") -> None: ...

def read_volume(
    path: StrPath,
    series: str | None = None,
    resample_uneven_slices: bool = False,
    replace_non_finite: float | None = None,
    max_memory_mib: int = 0,
) -> Volume:
    """Reads a volume file or DICOM folder (IoError, InvalidInput as the command line)."""

def phantom(
    size: Literal["small", "default", "full"] = "default",
    seed: int = 1,
    noise: float | None = None,
    position: Literal["supine", "prone"] = "supine",
    family: bool = False,
    spacing: Sequence[float] | None = None,
) -> tuple[Volume, dict[str, Any]]:
    """The built-in phantom and its truth (the dict of ``colonray phantom --truth``)."""

class Scene:
    """A scene; set() re-parses it with one override, exactly as ``--set key=value``."""

    def __init__(self) -> None:
        """The built-in default scene."""
    @staticmethod
    def default() -> Scene: ...
    @staticmethod
    def from_file(path: StrPath) -> Scene: ...
    @staticmethod
    def from_toml(text: str, name: str = "<toml text>", directory: StrPath = ".") -> Scene: ...
    def set(self, key: str, value: SceneValue | None = None) -> Scene:
        """scene.set("ao.samples", 64) or scene.set("ao.samples=64"); raises SceneError."""
    def copy(self) -> Scene: ...
    def __copy__(self) -> Scene: ...
    def __deepcopy__(self, memo: dict[Any, Any]) -> Scene: ...
    @property
    def name(self) -> str: ...
    @property
    def overrides(self) -> list[str]: ...
    @property
    def path(self) -> Literal["mesh", "implicit"]: ...
    @property
    def image_size(self) -> tuple[int, int]: ...

class Frame(TypedDict, total=False):
    image: npt.NDArray[np.float32]  # (H, W, 3) linear RGB
    srgb: npt.NDArray[np.uint8]  # (H, W, 3), the PNG's pixels
    depth: npt.NDArray[np.float32]  # (H, W), mm; +inf on a miss
    normal: npt.NDArray[np.float32]  # (H, W, 3)
    position: npt.NDArray[np.float32]  # (H, W, 3), world mm
    ao: npt.NDArray[np.float32]  # (H, W)
    shadow: npt.NDArray[np.float32]  # (H, W)

class Mesh(TypedDict):
    vertices: npt.NDArray[np.float64]  # (N, 3) world LPS mm
    normals: npt.NDArray[np.float32]  # (N, 3) into the lumen
    faces: npt.NDArray[np.int32]  # (M, 3)
    attributes: dict[str, npt.NDArray[Any]]

class Timing(TypedDict):
    stage: str
    seconds: float
    note: str

class StageRun(TypedDict):
    stage: str
    key: str
    seconds: float
    reused: bool

class Session:
    """One scene and its stages kept in memory across calls (one stage cache)."""

    def __init__(
        self, scene: Scene | None = None, *, volume: Volume | None = None, threads: int = 0, progress: bool = False
    ) -> None: ...
    @property
    def scene(self) -> Scene: ...
    def set(self, key: str, value: SceneValue | None = None) -> Session: ...
    def render(
        self,
        path: Literal["mesh", "implicit"] | None = None,
        camera: Mapping[str, SceneValue] | None = None,
        aovs: Sequence[Literal["depth", "normal", "position", "ao", "shadow"]] | None = None,
    ) -> Frame: ...
    def mesh(self, attributes: Sequence[str] = ()) -> Mesh: ...
    def volume(self) -> Volume: ...
    def truth(self) -> dict[str, Any] | None: ...
    def candidates(self, kind: Literal["all", "contrast-cluster", "contrast-elevated"] = "all") -> dict[str, Any]: ...
    def centerline(self) -> dict[str, Any]: ...
    def compare(
        self,
        sweep: Mapping[str, Sequence[Any]] | str | Sequence[str] | None = None,
        reference: Literal["implicit", "mesh"] = "implicit",
        seeds: int = 1,
        target_error: float | None = None,
        reference_ao_se: float = 0.002,
        reference_ao_max_samples: int = 16384,
        reference_ao_pass_samples: int = 1024,
        cache_dir: StrPath | None = None,
        use_cache: bool = True,
        report: StrPath | None = None,
    ) -> dict[str, Any]: ...
    def timings(self, merge: bool = False) -> list[Timing]: ...
    def stage_runs(self) -> list[StageRun]: ...
