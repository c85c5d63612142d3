# config: the text files people write (bench files, procedures): YAML read
# with positions kept, so every error names file:line:column, and quantities
# with units converted once, on load.
ratebench_module(config src/yaml_fields.cc src/quantity.cc)
target_link_libraries(ratebench_config PUBLIC ratebench::core yaml-cpp PRIVATE FastFloat::fast_float)
