# Copyright 2026 The kobuki_mrac authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""
What kind of bag a path names, checked before rosbags opens it.

A bag is a rosbag2 folder (with ``metadata.yaml``), its ``metadata.yaml``, a single ``.db3``
or ``.mcap`` storage file, or a ROS 1 ``.bag`` file. :func:`resolve` says which, after
checking each storage file's magic bytes and length (an empty, foreign or truncated file is a
:class:`~kobuki_mrac.bag.errors.BagError` with the reason), and :func:`default_store` picks the
typestore for connections without stored definitions: ROS 2 Humble for metadata versions up to
6, Jazzy after that, unless ``ros_distro`` in the metadata names another one; ROS 1 Noetic for
ROS 1 bags.
"""

from pathlib import Path
import struct

from rosbags.typesys import Stores
import yaml

from kobuki_mrac.bag.errors import BagError

__all__ = ['resolve', 'default_store']

_MAGIC = {
    'rosbag1': b'#ROSBAG V2.0\n',
    'mcap': b'\x89MCAP0\r\n',
    'sqlite3': b'SQLite format 3\x00',
}
_SUFFIX_KIND = {'.bag': 'rosbag1', '.mcap': 'mcap', '.db3': 'sqlite3'}
_DISTRO_STORES = {
    'humble': Stores.ROS2_HUMBLE,
    'iron': Stores.ROS2_IRON,
    'jazzy': Stores.ROS2_JAZZY,
    'kilted': Stores.ROS2_KILTED,
}


def _sniff_file(path, kind):
    """
    Check a storage file's magic and length before rosbags opens it.

    Parameters
    ----------
    path : pathlib.Path
        The file.
    kind : str
        ``'rosbag1'``, ``'mcap'`` or ``'sqlite3'``.

    Raises
    ------
    BagError
        Empty file, wrong magic (not a bag) or a file shorter than its own header says
        (truncated).

    """
    size = path.stat().st_size
    if size == 0:
        raise BagError(f'not a bag: {path} is an empty file (0 bytes)')
    with path.open('rb') as f:
        head = f.read(4096)
        magic = _MAGIC[kind]
        if not head.startswith(magic):
            label = {'rosbag1': 'a ROS 1 bag', 'mcap': 'an MCAP file',
                     'sqlite3': 'an SQLite database'}[kind]
            raise BagError(f'not a bag: {path} is not {label} (bad magic bytes)')
        if kind == 'mcap':
            f.seek(max(0, size - len(magic)))
            if size < 2 * len(magic) + 37 or f.read() != magic:
                raise BagError(f'truncated bag: {path} has no MCAP footer '
                               f'(recording interrupted or file cut at {size} bytes)')
        elif kind == 'sqlite3':
            if len(head) < 100:
                raise BagError(f'truncated bag: {path} is shorter than an SQLite header')
            (page_size,) = struct.unpack('>H', head[16:18])
            page_size = 65536 if page_size == 1 else page_size
            (change,) = struct.unpack('>I', head[24:28])
            (pages,) = struct.unpack('>I', head[28:32])
            (valid_for,) = struct.unpack('>I', head[92:96])
            if change == valid_for and pages and size < pages * page_size:
                raise BagError(f'truncated bag: {path} has {size} bytes, its header says '
                               f'{pages * page_size}')
        else:
            index_pos = _rosbag1_index_pos(head[len(magic):])
            if index_pos is None:
                raise BagError(f'damaged bag: {path} has no readable ROS 1 bag header')
            if index_pos == 0:
                raise BagError(f'unindexed bag: {path} was not closed (run rosbag reindex)')
            if index_pos >= size:
                raise BagError(f'truncated bag: {path} has {size} bytes, its index starts at '
                               f'{index_pos}')


def _rosbag1_index_pos(data):
    """Return ``index_pos`` from the bag header record of a ROS 1 bag, or None."""
    if len(data) < 4:
        return None
    (hlen,) = struct.unpack('<I', data[:4])
    header = data[4:4 + hlen]
    if len(header) < hlen:
        return None
    pos = 0
    while pos + 4 <= len(header):
        (flen,) = struct.unpack('<I', header[pos:pos + 4])
        field = header[pos + 4:pos + 4 + flen]
        pos += 4 + flen
        name, _, value = field.partition(b'=')
        if name == b'index_pos' and len(value) == 8:
            return struct.unpack('<Q', value)[0]
    return None


def _load_metadata(folder):
    """Load ``metadata.yaml`` of a rosbag2 folder as a dict (raises BagError)."""
    meta_path = folder / 'metadata.yaml'
    try:
        data = yaml.safe_load(meta_path.read_text())
        info = data['rosbag2_bagfile_information']
        version = int(info['version'])
        storage = str(info['storage_identifier'])
        files = [str(x) for x in info['relative_file_paths']]
    except (OSError, UnicodeDecodeError, yaml.YAMLError, KeyError, TypeError,
            ValueError) as err:
        raise BagError(f'not a bag: {meta_path} is not rosbag2 metadata '
                       f'({type(err).__name__}: {err})') from None
    return {
        'version': version, 'storage': storage, 'files': files,
        'ros_distro': info.get('ros_distro') or None,
        'compression_mode': (info.get('compression_mode') or '').lower(),
    }


def default_store(fmt, version, ros_distro):
    """Choose the typestore used for connections without stored definitions."""
    if fmt == 'rosbag1':
        return Stores.ROS1_NOETIC
    if ros_distro and ros_distro.lower() in _DISTRO_STORES:
        return _DISTRO_STORES[ros_distro.lower()]
    if version is not None and version <= 6:
        return Stores.ROS2_HUMBLE
    return Stores.ROS2_JAZZY


def resolve(path):
    """
    Work out what kind of bag a path names.

    Returns
    -------
    tuple
        ``(reader_path, fmt, storage, version, ros_distro, notes)``.

    """
    notes = []
    if not path.exists():
        raise BagError(f'bag path does not exist: {path}')
    if path.is_file() and path.name == 'metadata.yaml':
        path = path.parent
    if path.is_dir():
        if not (path / 'metadata.yaml').is_file():
            files = sorted(x for x in path.iterdir()
                           if x.is_file() and x.suffix in ('.mcap', '.db3'))
            if len(files) != 1:
                raise BagError(f'not a bag: folder {path} has no metadata.yaml '
                               f'and {len(files)} .mcap/.db3 files')
            notes.append(f'folder has no metadata.yaml; reading {files[0].name} alone')
            path = files[0]
        else:
            meta = _load_metadata(path)
            if meta['storage'] not in ('mcap', 'sqlite3'):
                raise BagError(f'unsupported bag: storage {meta["storage"]!r} in {path}')
            for name in meta['files']:
                fpath = path / Path(name).name
                if not fpath.exists():
                    raise BagError(f'damaged bag: {fpath.name} listed in metadata.yaml '
                                   f'is missing from {path}')
                if meta['compression_mode'] != 'file':
                    _sniff_file(fpath, meta['storage'])
            return path, 'rosbag2', meta['storage'], meta['version'], meta['ros_distro'], notes
    kind = _SUFFIX_KIND.get(path.suffix)
    if kind is None:
        raise BagError(f'not a bag: {path} (expected a rosbag2 folder, metadata.yaml, .db3, '
                       f'.mcap or .bag file)')
    _sniff_file(path, kind)
    if kind == 'rosbag1':
        return path, 'rosbag1', 'rosbag1', None, None, notes
    version = ros_distro = None
    sibling = path.parent / 'metadata.yaml'
    if sibling.is_file():
        try:
            meta = _load_metadata(path.parent)
        except BagError:
            meta = None
        if meta and path.name in [Path(x).name for x in meta['files']]:
            version, ros_distro = meta['version'], meta['ros_distro']
    return path, 'rosbag2', kind, version, ros_distro, notes
