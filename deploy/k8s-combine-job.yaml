# The combine step of deploy/k8s-verify-job.yaml (apply it once that Job is complete): the
# verdict in the pod's log and its exit code, /data/shards/report.json on the volume.
apiVersion: batch/v1
kind: Job
metadata:
  name: hjrl-combine
spec:
  backoffLimit: 0
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: combine
          image: IMAGE
          command: ["sh", "-c"]
          args:
            - hjrl-verify combine /data/shards/part.*.json --json /data/shards/report.json
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: hjrl-data}
