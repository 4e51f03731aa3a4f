"""The shipped Foxglove layout, built with the SDK's typed ``foxglove.layouts`` (ROS-free).

``config/foxglove/pointing.json`` is :func:`layout_json` written out
(``python -m pos_live.layout config/foxglove/pointing.json``; a test checks the shipped file
equals it and that every message path in it is a channel and field of
:mod:`pos_live.channels`). Panels: the x-y path of the true tilt against the reference, the
tracking error per axis against time, the drive per axis, MVSTC's estimates and health, a
real-time run's deadline lateness, the event log and the controller's parameters.
"""

import json
import re
import sys
from pathlib import Path
from typing import List

from pos_live.channels import CHANNELS, EVENTS_CHANNEL, TOPIC_PREFIX

__all__ = ['build_layout', 'layout_json', 'message_paths', 'split_path', 'main']

_REFERENCE, _TILT, _ERROR, _DRIVE, _MVSTC, _DEADLINE = (
    f'{TOPIC_PREFIX}/{name}' for name in ('reference', 'tilt', 'error', 'drive', 'mvstc',
                                           'deadline'))
assert all(topic in CHANNELS for topic in (_REFERENCE, _TILT, _ERROR, _DRIVE, _MVSTC,
                                           _DEADLINE))


def _time_plot(fl, title: str, label: str, series) -> object:
    return fl.PlotPanel(title=title, config=fl.PlotConfig(
        paths=[fl.PlotSeries(value=value, label=name, **extra)
               for value, name, extra in series],
        y_axis_label=label, show_legend=True, time_window_mode='automatic'))


def build_layout():
    """The layout (a ``foxglove.layouts.Layout``)."""
    import foxglove.layouts as fl
    path = fl.PlotPanel(title='x-y path: true tilt and reference [rad]', config=fl.PlotConfig(
        x_axis_val='custom', axis_scales_mode='lockedScales', show_legend=True,
        x_axis_label='about +x [rad]', y_axis_label='about +y [rad]',
        paths=[fl.PlotSeries(value=f'{_TILT}.true.y', x_value_path=f'{_TILT}.true.x',
                             label='true tilt'),
               fl.PlotSeries(value=f'{_REFERENCE}.reference.y',
                             x_value_path=f'{_REFERENCE}.reference.x', label='reference',
                             line_style='dashed')]))
    error = _time_plot(fl, 'Tracking error: true - reference [rad]', 'error [rad]', [
        (f'{_ERROR}.error.x', 'x', {}), (f'{_ERROR}.error.y', 'y', {})])
    drive = _time_plot(fl, 'Drive [V]', 'u [V]', [
        (f'{_DRIVE}.drive.x', 'x', {}), (f'{_DRIVE}.drive.y', 'y', {})])
    estimates = _time_plot(fl, 'MVSTC estimates (parameter_names)', 'estimate', [
        (f'{_MVSTC}.parameters', 'estimate', {'array_expansion': 'byIndex'})])
    health = _time_plot(fl, 'MVSTC health and covariance trace', '', [
        (f'{_MVSTC}.health', 'health', {'line_interpolation': 'step'}),
        (f'{_MVSTC}.covariance_trace', 'covariance trace', {})])
    lateness = _time_plot(fl, 'Deadline lateness (real-time runs) [ns]', 'lateness [ns]', [
        (f'{_DEADLINE}.lateness_ns', 'lateness', {})])
    events = fl.LogPanel(title='Events', config=fl.LogConfig(
        topic_to_render=EVENTS_CHANNEL, show_level=True, show_name=True, show_time=True))
    parameters = fl.ParametersPanel(title='Controller parameters')

    def column(*items):
        return fl.SplitContainer(direction='column', items=[
            fl.SplitItem(content=item, proportion=1) for item in items])
    return fl.Layout(content=fl.SplitContainer(direction='row', items=[
        fl.SplitItem(proportion=1, content=column(path, events)),
        fl.SplitItem(proportion=1, content=column(error, drive, lateness)),
        fl.SplitItem(proportion=1, content=fl.TabContainer(tabs=[
            fl.TabItem(title='MVSTC', content=column(estimates, health)),
            fl.TabItem(title='Parameters', content=parameters)])),
    ]))


def layout_json() -> str:
    """The layout as the Foxglove app imports it (indented, one trailing newline)."""
    return json.dumps(json.loads(build_layout().to_json()), indent=2) + '\n'


_PATH_KEYS = ('value', 'xValuePath', 'timestampPath', 'topicToRender')


def message_paths(document) -> List[str]:
    """Every message path (or topic) a layout document uses, in document order."""
    found = []

    def walk(node) -> None:
        if isinstance(node, dict):
            for key, value in node.items():
                if key in _PATH_KEYS and isinstance(value, str) and value.startswith('/'):
                    found.append(value)
                else:
                    walk(value)
        elif isinstance(node, list):
            for item in node:
                walk(item)
    walk(document)
    return found


def split_path(path: str, topics) -> tuple:
    """(topic, field) of message path ``path`` (``/live/tilt.true.x`` → ``/live/tilt``,
    ``true.x``), the topic the longest of ``topics`` it starts with, index brackets dropped
    from the field; (None, path) if no topic matches."""
    for topic in sorted(topics, key=len, reverse=True):
        if path == topic or path.startswith(topic + '.'):
            return topic, re.sub(r'\[[^\]]*\]', '', path[len(topic) + 1:])
    return None, path


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print('usage: python -m pos_live.layout OUTPUT.json', file=sys.stderr)
        return 2
    Path(argv[0]).write_text(layout_json(), encoding='utf-8')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
