"""Message definitions and type hashes of installed ROS interfaces (ROS-free).

Looks the interface files up in the ament prefixes (``AMENT_PREFIX_PATH``), the way rosbag2's
``LocalMessageDefinitionSource`` does: the complete ``ros2msg`` definition is the type's
``.msg`` text, then each dependency (depth first, each once, in sorted order per level)
after a line of 80 ``=`` and a line ``MSG: <type as written>``. The RIHS01 type hash comes
from the ``.json`` type description rosidl installs beside the ``.msg``.
"""

import json
import os
import re
from pathlib import Path
from typing import Iterable, List, Optional

from pos_recording.errors import BagError

__all__ = ['MessageDefinitions']

_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVES = {'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16',
               'uint16', 'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'}
_DELIMITER = '=' * 80 + '\n'


class MessageDefinitions:
    """Finds ``.msg`` texts and type hashes under ament prefixes."""

    def __init__(self, prefixes: Optional[Iterable[str]] = None):
        if prefixes is None:
            prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
                        if p]
        self.prefixes: List[Path] = [Path(p) for p in prefixes]

    def _interface_file(self, type_name: str, suffix: str) -> Path:
        parts = type_name.split('/')
        if len(parts) == 2:
            package, kind, name = parts[0], 'msg', parts[1]
        elif len(parts) == 3:
            package, kind, name = parts
        else:
            raise BagError(f"message type '{type_name}': expected pkg/msg/Type")
        for prefix in self.prefixes:
            candidate = prefix / 'share' / package / kind / (name + suffix)
            if candidate.is_file():
                return candidate
        raise BagError(f"message type '{type_name}': no {kind}/{name}{suffix} in the share "
                       f'directory of {package} under AMENT_PREFIX_PATH')

    def text(self, type_name: str) -> str:
        """The .msg text of one type."""
        return self._interface_file(type_name, '.msg').read_text(encoding='utf-8')

    def full_text(self, type_name: str) -> str:
        """The complete ros2msg definition (the type and all its dependencies)."""
        seen = set()

        def append(name: str) -> str:
            text = self.text(name)
            package = name.split('/')[0]
            result = text
            for dependency in _dependencies(text, package):
                if dependency not in seen:
                    seen.add(dependency)
                    result += '\n' + _DELIMITER + 'MSG: ' + dependency + '\n'
                    result += append(dependency)
            return result

        return append(type_name)

    def type_hash(self, type_name: str) -> str:
        """RIHS01 hash of the type, or '' if its description is not installed."""
        try:
            path = self._interface_file(type_name, '.json')
        except BagError:
            return ''
        description = json.loads(path.read_text(encoding='utf-8'))
        full_name = type_name if type_name.count('/') == 2 else type_name.replace(
            '/', '/msg/', 1)
        for entry in description.get('type_hashes', []):
            if entry.get('type_name') == full_name:
                return entry.get('hash_string', '')
        return ''


def _dependencies(text: str, package: str) -> List[str]:
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVES:
            continue
        found.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return sorted(found)
