- op: replace
  path: /spec/replicas
  value: 2
- op: replace
  path: /spec/template/spec/containers/0/args
  value: ["--coordinator", "tessera-coordinator:7411", "--threads", "1", "--cache", "/var/lib/tessera/cache"]
- op: replace
  path: /spec/template/spec/containers/0/resources
  value: {requests: {cpu: "1", memory: 1Gi}, limits: {cpu: "1", memory: 2Gi}}
