"""The study of paper 000 §VI on simulated subjects: population, protocol, parallel runs,
statistics and the report (``hrc study``)."""

from hrc_cpp.experiment.population import Subject, draw
from hrc_cpp.experiment.protocol import PHASES, Protocol, run_subject
from hrc_cpp.experiment.runner import StudyResult, run_study

__all__ = ["PHASES", "Protocol", "StudyResult", "Subject", "draw", "run_study", "run_subject"]
