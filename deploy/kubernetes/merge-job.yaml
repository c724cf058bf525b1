# After batch-job.yaml has completed: checks every shard's manifest and writes the
# campaign summary and status table over all of them (deploy/README.md).
apiVersion: batch/v1
kind: Job
metadata:
  name: grapple-campaign-merge
spec:
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: merge
          image: REGISTRY/grapple:latest
          command: ["grapple", "batch", "merge", "s3://BUCKET/results"]
          envFrom:
            - secretRef:
                name: grapple-s3
