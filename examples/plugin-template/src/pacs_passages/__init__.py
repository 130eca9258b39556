"""pacs-passages: a third-party domain for pacs, the template to copy for your own.

A robot drives through one of two passages that may be blocked, reading them
with a categorical sensor (open/closed, sometimes wrong) from a handful of
observation points, or takes the long way round. The modules:

- :mod:`pacs_passages.world`: the geometry (cm), the sensor model and Bayes' rule;
- :mod:`pacs_passages.scenario`: a scenario's parameters and their TOML form;
- :mod:`pacs_passages.planner`: the anytime planner (:class:`pacs.AnytimePlanner`);
- :mod:`pacs_passages.domain`: the :class:`pacs.Domain` the scheduler runs;
- :mod:`pacs_passages.spec`: the :class:`pacs.DomainSpec` registered under the
  entry-point group ``pacs.domains``.
"""

__version__ = "0.1.0"
