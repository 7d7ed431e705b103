# expect: name: must be 1–64 characters
name: ../../etc/passwd
grains: {count: 10}
