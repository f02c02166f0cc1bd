- op: replace
  path: /spec/resources/requests/storage
  value: 1Gi
