"""A diagram file: the frozen model (:mod:`.reader`), its YAML source locations (:mod:`.yamlsrc`),
the resolved diagram written back (:mod:`.writer`) and the JSON Schema (:mod:`.schema`)."""
