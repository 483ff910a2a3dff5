"""Contingent-planning benchmarks (CLG, K-replanner, SDR, CPOR) converted to POrTAL problem folders.

``convert(domain, problem)`` gives a :class:`Conversion` (the three files' texts and a summary);
``Conversion.write(folder)`` writes them. A problem that uses what this project cannot express is
refused with :class:`ConversionRefused`, a :class:`~portal_service.errors.ProblemError` whose one
line names the file and the construct. docs/MODELLING.md, "Contingent benchmarks", explains the
translation.
"""

from portal_service.scenarios.contingent.convert import (MAX_CANDIDATES, MAX_REPEATED_EFFECTS, Conversion,
                                                         EntitySummary, convert)
from portal_service.scenarios.contingent.source import ConversionRefused

__all__ = ["MAX_CANDIDATES", "MAX_REPEATED_EFFECTS", "Conversion", "ConversionRefused", "EntitySummary", "convert"]
