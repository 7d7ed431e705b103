# expect: invalid YAML
grains: !!python/object/apply:os.system ["touch /tmp/silowf-pwned"]
