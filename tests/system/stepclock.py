"""The test's side of stepclock.c: build it, run a process under it, and step that process's wall clock."""

import ctypes
import mmap
import os
import shutil
import subprocess
from pathlib import Path

SOURCE = Path(__file__).with_name("stepclock.c")


class StepClock:
    def __init__(self, tmp: Path):
        cc = shutil.which(os.environ.get("CC", "cc")) or shutil.which("gcc")
        assert cc, "stepclock needs a C compiler (the planner's compiled derivatives use the same one)"
        self.library = tmp / "libstepclock.so"
        subprocess.run([cc, "-O2", "-shared", "-fPIC", "-o", str(self.library), str(SOURCE), "-ldl"], check=True)
        self.file = tmp / "stepclock.offset"
        self.file.write_bytes(bytes(8))
        self._fd = os.open(self.file, os.O_RDWR)
        self._map = mmap.mmap(self._fd, 8, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
        self._offset = ctypes.c_int64.from_buffer(self._map)

    @property
    def env(self) -> dict[str, str]:
        """What a process runs under to have its clock stepped."""
        return {"LD_PRELOAD": str(self.library), "STEPCLOCK_FILE": str(self.file)}

    def step(self, seconds: float) -> None:
        """The process's wall clock jumps by `seconds` (from where the last step left it)."""
        self._offset.value += int(seconds * 1e9)

    def close(self) -> None:
        del self._offset
        self._map.close()
        os.close(self._fd)
