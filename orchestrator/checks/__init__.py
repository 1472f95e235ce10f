"""pytest checks of co-simulations for users of the bundle.

Installing the project registers the pytest plugin :mod:`orchestrator.checks.plugin`
(entry point group ``pytest11``), so that in any folder, without a ``conftest.py``:

* the fixture ``cosim`` runs scenarios: ``cosim.run("passive-bump", set={"plant.m_c": 100})``
  returns a result with ``.kpis``, ``.data`` and ``.meta``;
* every ``*.scenario.json`` file pytest collects becomes tests: one per bound of its
  ``"expect"`` block and one for its golden ``"reference"`` (:mod:`orchestrator.checks.spec`, read by
  :mod:`orchestrator.checks.parse`);
* ``pytest --suspension-update-references`` records the golden references again.

The subpackage stays light to import: the plugin is loaded by every pytest run in an
environment where the project is installed, and it imports the co-simulation only when a
check needs it.
"""
