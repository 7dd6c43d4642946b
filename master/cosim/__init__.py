"""The co-simulation core (libcosim's): the literal FMI 2.0 layer (:mod:`.fmi`), the
system of units and connections (:mod:`.system`), the stepping algorithms
(:mod:`.algorithm`), the generated step (:mod:`.codegen`), external signals
(:mod:`.signals`), the execution (:mod:`.execution`) and its observers
(:mod:`.observers`).  It knows no TOML, no files and no command line."""
