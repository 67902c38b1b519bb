"""robosuite's console messages: hidden by default, shown with ``HYTL_VERBOSE=1``.

robosuite prints five warnings when it is imported (no private macro file, no
robosuite_models, no mink-based IK) and an INFO line whenever an env is built (the controller
config's path), none of which concern a HyTL env, on stderr, in every RL library's output.
``import hytl_envs`` filters them (:func:`quiet_robosuite`); robosuite's errors always show.
Set the environment variable ``HYTL_VERBOSE=1`` to see everything (it reaches the worker
processes of vector envs too); ``hytl-train --verbose`` and the other tools' ``--verbose`` do the
same for one run. The filter sits on robosuite's logger, so it works whether robosuite is
imported before or after it is set, but only messages logged after it is set are filtered.
"""

from __future__ import annotations

import logging
import os

#: The logger robosuite writes its console messages to.
ROBOSUITE_LOGGER = "robosuite_logs"
#: The environment variable that shows robosuite's messages (any value but ``""`` and ``"0"``).
VERBOSE_VARIABLE = "HYTL_VERBOSE"


class _ErrorsOnly(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        return record.levelno >= logging.ERROR


def verbose_requested() -> bool:
    """Whether ``HYTL_VERBOSE`` asks for robosuite's messages."""
    return os.environ.get(VERBOSE_VARIABLE, "") not in ("", "0")


def quiet_robosuite(verbose: bool = False) -> None:
    """Keep robosuite's warnings and INFO lines out of the console unless ``verbose`` (or
    ``HYTL_VERBOSE`` is set). Its errors still show."""
    logger = logging.getLogger(ROBOSUITE_LOGGER)
    for existing in [f for f in logger.filters if isinstance(f, _ErrorsOnly)]:
        logger.removeFilter(existing)
    if not (verbose or verbose_requested()):
        logger.addFilter(_ErrorsOnly())


def robosuite_is_quiet() -> bool:
    """Whether :func:`quiet_robosuite` filters robosuite's console messages in this process."""
    return any(isinstance(f, _ErrorsOnly) for f in logging.getLogger(ROBOSUITE_LOGGER).filters)
