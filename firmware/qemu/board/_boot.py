# Run by the firmware at every reset (firmware/qemu/emucap: usloc_m4_init): littlefs on the RAM
# disk mounted at /, formatted the first time. The RAM disk lives outside the heap and keeps its
# files across soft resets (not across a restart of QEMU).
import sys

import ramdisk
import vfs

_bdev = ramdisk.RAMDisk()
try:
    vfs.mount(_bdev, "/")
except OSError:
    vfs.VfsLfs2.mkfs(_bdev)
    vfs.mount(_bdev, "/")
sys.path.append("/lib")
del _bdev
