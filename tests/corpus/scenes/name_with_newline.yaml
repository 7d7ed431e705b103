# expect: name: must be 1–64 characters
name: "a\nshell rm -rf /"
grains: {count: 10}
