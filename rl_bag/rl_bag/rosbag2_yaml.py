"""YAML laid out the way rosbag2's yaml-cpp emitter lays it out, through a PyYAML Dumper.

rosbag2 serialises its metadata (metadata.yaml, the ``rosbag2`` MCAP metadata record, the
``offered_qos_profiles`` channel metadata) with yaml-cpp; matching its layout keeps our bags
indistinguishable from ``ros2 bag record`` output. What differs from PyYAML's defaults: block
sequences are indented under their key, null is ``~``, strings that cannot stay plain are
double-quoted, lines are never folded, and there is no trailing newline (``YAML::Dump``).
"""
from __future__ import annotations

import yaml


class Rosbag2Dumper(yaml.SafeDumper):

    def increase_indent(self, flow=False, indentless=False):
        # yaml-cpp indents a block sequence under its mapping key; PyYAML would not.
        return super().increase_indent(flow, False)

    def choose_scalar_style(self):
        style = super().choose_scalar_style()
        return '"' if style == "'" else style


Rosbag2Dumper.add_representer(
    type(None), lambda dumper, _: dumper.represent_scalar('tag:yaml.org,2002:null', '~'))


def dump(node) -> str:
    """Like ``YAML::Dump``: block style, insertion order, no trailing newline."""
    text = yaml.dump(node, Dumper=Rosbag2Dumper, default_flow_style=False, sort_keys=False,
                     indent=2, width=1 << 30, allow_unicode=True)
    return text[:-1] if text.endswith('\n') else text
