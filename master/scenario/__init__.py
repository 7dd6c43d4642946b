"""Scenarios: the TOML document (:mod:`.document`), its envelope (:mod:`.schema`),
the expression language (:mod:`.expressions`), SSP export and import (:mod:`.ssp`),
loading a name, file or archive (:mod:`.loader`) and running one (:mod:`.simulate`).
Above :mod:`master.cosim`."""
