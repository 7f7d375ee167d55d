# A sharded check as a Kubernetes Indexed Job (deploy/README.md): N pods, pod I runs shard
# I of N (JOB_COMPLETION_INDEX), all writing to one shared volume; a second Job combines.
# Edit IMAGE, the claim name, CERT and N (completions and parallelism below, N in the
# command), then:
#   kubectl apply -f deploy/k8s-verify-job.yaml
#   kubectl wait --for=condition=complete job/hjrl-shards --timeout=2h
#   kubectl apply -f deploy/k8s-combine-job.yaml && kubectl logs -f job/hjrl-combine
apiVersion: batch/v1
kind: Job
metadata:
  name: hjrl-shards
spec:
  completionMode: Indexed
  completions: 8        # N
  parallelism: 8
  backoffLimit: 2
  template:
    spec:
      restartPolicy: Never
      containers:
        - name: shard
          image: IMAGE      # an image with hjrl-verify on its PATH
          resources:
            requests: {cpu: "2", memory: 4Gi}
          command: ["sh", "-c"]
          args:
            - >-
              hjrl-verify /data/CERT.cert.json
              --shard "${JOB_COMPLETION_INDEX}/8"
              --partial "/data/shards/part.${JOB_COMPLETION_INDEX}.json"
              --threads 2 --quiet
          volumeMounts:
            - {name: data, mountPath: /data}
      volumes:
        - name: data
          persistentVolumeClaim: {claimName: hjrl-data}   # ReadWriteMany: every pod writes
